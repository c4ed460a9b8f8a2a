"""Evaluation protocols on a fresh smoke policy: tiny batches and 0.3 s trials, one shared compiled rollout.

Every protocol below runs 15 steps with at most 8 envs, so all of them (and the baseline runs) reuse one compiled
rollout (the batch is padded to evaluate.BATCH_MULTIPLE).
"""
import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_morl import evaluate, inference

SHORT = dict(duration_s=0.3, steady_s=0.2)


@pytest.fixture(scope="module")
def policy(smoke_config):
  return evaluate.init_policy(smoke_config, seed=1, name="smoke")


def _read(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def _check_front(entry):
  assert set(entry) >= {"reference_point", "hypervolume", "expected_utility", "cardinality", "front"}
  assert entry["hypervolume"] >= 0
  assert entry["cardinality"] == len(entry["front"]) <= entry["num_points"]
  ref = np.asarray(entry["reference_point"])
  # Every front point that dominates the reference adds volume; none can exceed the box to the origin.
  assert entry["hypervolume"] <= np.prod(-ref) + 1e-9


def _check_mse(rows):
  for r in rows:
    comp = "mean_w_z" if "torque" in r["condition"] else "mean_v_x"
    for target, mse in (("target_command", "mse_command"), ("target_force", "mse_force")):
      # Jensen: the mean squared error is at least the squared error of the mean.
      assert float(r[mse]) >= (float(r[comp]) - float(r[target])) ** 2 - 1e-5, r


def test_tradeoff_writes_files(policy, tmp_path):
  report = evaluate.tradeoff(policy, policy, weights=(0.0, 2.0), forces=(20.0,), torques=(5.0,), **SHORT)
  paths = evaluate.write_report(report, tmp_path)
  assert sorted(p.name for p in paths) == ["tradeoff.csv", "tradeoff.json", "tradeoff.png"]
  rows = _read(tmp_path / "tradeoff.csv")
  assert len(rows) == 2 * 2 * 2  # roles x weights x setups
  assert {r["target_force"] for r in rows} == {"-0.6", "-0.75"}  # k F and k_tau tau, opposing the command
  assert {(r["w_c"], r["w_f"]) for r in rows} == {("0.0", "2.0"), ("2.0", "0.0")}
  _check_mse(rows)
  summary = json.loads((tmp_path / "tradeoff.json").read_text())
  assert [e["condition"] for e in summary["pareto"]["policy"]] == ["force 20 N", "torque 5 N m"]
  # Reference: -2 |v_c - k F|^2 = -2 (1 + 0.6)^2.
  np.testing.assert_allclose(summary["pareto"]["policy"][0]["reference_point"], [-5.12, -5.12], rtol=1e-5)
  for e in summary["pareto"]["policy"] + summary["pareto"]["baseline"]:
    _check_front(e)
  # The same policy as its own baseline: identical trials.
  assert summary["pareto"]["policy"] == summary["pareto"]["baseline"]


def test_orthogonal_traces(policy, tmp_path):
  report = evaluate.orthogonal(policy, None, weights=(0.0, 1.0), **SHORT)
  evaluate.write_report(report, tmp_path)
  rows, traces = _read(tmp_path / "orthogonal.csv"), _read(tmp_path / "orthogonal_traces.csv")
  assert len(rows) == 2 and len(traces) == 2 * 15
  assert rows[0]["target_command"] == "1 0" and rows[0]["target_force"] == "0 0.9"
  # Planar MSE from the trace equals the one reported, over the last 10 steps.
  v = np.array([[float(t["v_x"]), float(t["v_y"])] for t in traces if t["w_c"] == rows[0]["w_c"]])[-10:]
  np.testing.assert_allclose(float(rows[0]["mse_force"]), np.mean(np.sum((v - [0.0, 0.9]) ** 2, axis=1)), rtol=1e-4)
  assert (tmp_path / "orthogonal.png").stat().st_size > 0


def test_switching_segments(policy, tmp_path):
  report = evaluate.switching(policy, policy, duration_s=0.3, steady_s=0.04)
  evaluate.write_report(report, tmp_path)
  traces = _read(tmp_path / "switching_traces.csv")
  first = [t for t in traces if t["policy"] == "policy" and t["pattern"] == "2 0 2"
           and t["condition"] == "force F_x = 20 N"]
  assert [float(t["w_c"]) for t in first] == [2.0] * 5 + [0.0] * 5 + [2.0] * 5
  rows = _read(tmp_path / "switching.csv")
  assert len(rows) == 2 * 2 * 4 * 3  # roles x patterns x conditions x segments
  summary = json.loads((tmp_path / "switching.json").read_text())
  assert len(summary["pareto"]["policy"]) == 4
  for e in summary["pareto"]["policy"]:
    _check_front(e)


def test_robustness_table(policy, tmp_path):
  report = evaluate.robustness(policy, policy, magnitudes=(40.0,), trials=2, duration_s=0.3, period_s=0.1,
                               impulse_s=0.06)
  paths = evaluate.write_report(report, tmp_path)
  assert {p.name for p in paths} >= {"robustness.csv", "robustness_table.csv", "robustness_table.md",
                                     "robustness.json", "robustness.png"}
  trials = _read(tmp_path / "robustness.csv")
  assert len(trials) == 3 * 2 * 2  # MORL settings x trials x roles
  table = json.loads((tmp_path / "robustness.json").read_text())["table"]
  for t in table:
    ok = [float(r["peak_rms_torque"]) for r in trials
          if r["setting"] == t["setting"] and r["policy"] == t["role"] and r["success"] == "True"]
    assert t["success_rate"] == len(ok) / 2
    if ok:
      assert t["peak_torque"] == pytest.approx(np.mean(ok), rel=1e-6)
  md = (tmp_path / "robustness_table.md").read_text()
  assert md.splitlines()[0].startswith("| Force | Policy | MORL-c | MORL-m | MORL-f")
  assert "Success Rate" in md and "Peak Torque" in md


def test_robustness_intervals_and_paired_counts():
  """Wilson intervals and the paired split against the baseline, from hand-made trials (no rollout)."""
  def trials(role, setting, successes):
    return [dict(policy=role, setting=setting, force=60.0, trial=j, success=ok, peak_rms_torque=10.0 + j)
            for j, ok in enumerate(successes)]
  base = [True] * 6 + [False] * 4
  mine = [False] * 6 + [False, False, True, True]  # loses trials 0-5 that the baseline survives, wins 8-9
  rows = trials("policy", "MORL-c", mine) + trials("policy", "MORL-m", base) + trials("baseline", "baseline", base)
  table = {t["setting"]: t for t in evaluate._robustness_table(rows, (60.0,))}  # pylint: disable=protected-access
  c, m, b = table["MORL-c"], table["MORL-m"], table["baseline"]
  assert (c["only_policy"], c["only_baseline"]) == (2, 6)
  # Exact two-sided McNemar: 2 of 8 discordant pairs, 2 * P(X <= 2) for X ~ Bin(8, 1/2) = 2 * 37 / 256.
  assert c["paired_p"] == pytest.approx(74 / 256)
  assert (m["only_policy"], m["only_baseline"], m["paired_p"]) == (0, 0, 1.0)
  assert b["only_policy"] is None and b["paired_p"] is None
  # Wilson 95 % for 6 of 10: centre (6 + z^2/2) / (10 + z^2), half-width z sqrt(p q n + z^2/4) / (n + z^2).
  z = 1.959964
  centre, half = (6 + z * z / 2) / (10 + z * z), z * np.sqrt(0.6 * 0.4 * 10 + z * z / 4) / (10 + z * z)
  assert (m["success_low"], m["success_high"]) == pytest.approx((centre - half, centre + half), abs=1e-4)
  assert c["success_low"] < c["success_rate"] == 0.2 < c["success_high"]
  md = evaluate._robustness_markdown(list(table.values()), (60.0,))  # pylint: disable=protected-access
  assert "| 60 N | Success Rate | 60% | 20% | 60% |" in md
  assert "2 / 6 (0.29)" in md and "0 / 0 (1)" in md


def test_compliance_smallest_force(policy, tmp_path):
  report = evaluate.compliance(policy, None, forces=(0.0, 30.0), torques=(0.0, 6.0), threshold=-10.0,
                               yaw_threshold=10.0, **SHORT)
  evaluate.write_report(report, tmp_path)
  summary = json.loads((tmp_path / "compliance.json").read_text())
  rows = _read(tmp_path / "compliance.csv")
  assert len(rows) == 6
  standing = [r for r in rows if r["fell"] == "False"]
  # A threshold every response passes picks the smallest standing magnitude; one nothing reaches gives None.
  expected_x = min((float(r["magnitude"]) for r in standing if r["axis"] == "x"), default=None)
  assert summary["smallest"]["policy"]["x"] == expected_x
  assert summary["smallest"]["policy"]["yaw"] is None
  assert [e["condition"] for e in summary["pareto"]["policy"]] == ["x", "y", "yaw"]
  np.testing.assert_allclose(summary["pareto"]["policy"][0]["reference_point"], [-2 * 0.9 ** 2] * 2, rtol=1e-5)


def test_settle_time_synthetic():
  speed = np.array([[0.5, 0.1, 0.5], [0.2, 0.1, 0.1], [0.1, 0.3, 0.2], [0.05, 0.1, 0.2]])  # [T=4, B=3]
  # Last step above 0.15: t=1 (settled after 2 steps), never (0), still above at the end (NaN).
  np.testing.assert_allclose(evaluate.settle_time(speed, 0.15, 0.5), [1.0, 1.5, np.nan])
  np.testing.assert_allclose(evaluate.settle_time(speed[:, :1] * 0.0, 0.15, 0.5), [0.0])


def test_trailing_mean_removes_a_sway_of_its_period():
  t = np.arange(60)
  sway = np.stack([0.3 * np.sin(2 * np.pi * t / 12), 0.05 + 0.2 * np.cos(2 * np.pi * t / 12)], axis=-1)  # [T, 2]
  mean = evaluate.trailing_mean(sway, 12)
  np.testing.assert_allclose(mean[11:], np.tile([0.0, 0.05], (49, 1)), atol=1e-12)  # the drift alone is left
  np.testing.assert_allclose(mean[:3], np.cumsum(sway[:3], axis=0) / np.arange(1, 4)[:, None])  # shorter at the start
  np.testing.assert_allclose(evaluate.trailing_mean(sway, 1), sway, atol=1e-12)


def test_release_protocol(policy, tmp_path):
  report = evaluate.release(policy, None, weights=(0.0, 2.0), forces=(20.0,), directions=("+x", "-y"),
                            hold_s=0.16, after_s=0.14, threshold=1e-6, within_s=0.1)
  paths = evaluate.write_report(report, tmp_path)
  assert sorted(p.name for p in paths) == ["release.csv", "release.json", "release.png", "release_traces.csv"]
  rows, traces = _read(tmp_path / "release.csv"), _read(tmp_path / "release_traces.csv")
  assert len(rows) == 4 and len(traces) == 4 * 15
  assert [float(t["t"]) for t in traces[:15]][6:9] == [-0.02, 0.0, 0.02]  # 8 steps held (the 8th ends at 0), 7 after
  for r in rows:  # a robot never stops to 1e-6 m/s: settle is NaN, none at rest
    assert r["settle_s"] == "nan" and r["at_rest"] == "False"
  summary = json.loads((tmp_path / "release.json").read_text())
  assert summary["at_rest"]["policy"]["trials"] == 4 and summary["at_rest"]["policy"]["at_rest"] == 0


def test_standing_protocol(policy, tmp_path):
  """Zero actions hold the home pose under PD control: every trial stands; the random smoke policy kicks."""
  still = policy._replace(params=policy.params.replace(actor=jax.tree.map(jnp.zeros_like, policy.params.actor)),
                          name="still")
  report = evaluate.standing(still, policy, weights=(0.0, 2.0), trials=2, duration_s=0.3, steady_s=0.2)
  paths = evaluate.write_report(report, tmp_path)
  assert sorted(p.name for p in paths) == ["standing.csv", "standing.json", "standing_table.md"]
  rows = _read(tmp_path / "standing.csv")
  assert len(rows) == 2 * 2 * 2  # roles x weights x trials
  for r in rows:
    assert r["stands"] == str(float(r["feet_down"]) >= 0.95 and r["fell"] == "False")
  held = [r for r in rows if r["policy"] == "policy"]
  assert all(float(r["feet_down"]) == 1.0 for r in held), held
  assert not any(r["stands"] == "True" for r in rows if r["policy"] == "baseline")
  summary = json.loads((tmp_path / "standing.json").read_text())
  assert summary["standing"]["policy"]["stands"] == summary["standing"]["policy"]["trials"] == 4
  assert "| still | 2 | 2 / 2 | 100 % |" in (tmp_path / "standing_table.md").read_text()


def test_fixed_preference_policies_are_fed_their_own(smoke_config):
  baseline = smoke_config.copy_and_resolve_references()
  baseline.env.mode = "baseline"
  ev = evaluate.evaluator(baseline)
  np.testing.assert_allclose(ev.preferences([(0.0, 2.0, 1.0), (1.0, 1.0, 1.0)]), [[2.0, 0.0, 1.0]])
  np.testing.assert_allclose(evaluate.evaluator(smoke_config).preferences([(0.0, 2.0, 1.0)]), [[0.0, 2.0, 1.0]])


def test_trunk_yaw_ignores_pitch_and_roll():
  def quat(axis, angle):
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(axis, float)])

  def mul(a, b):
    (w1, x1, y1, z1), (w2, x2, y2, z2) = a, b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])

  for yaw in (-3.0, -1.0, 0.0, 0.7, 3.1):
    q = mul(quat([0, 0, 1], yaw), mul(quat([0, 1, 0], 0.3), quat([1, 0, 0], -0.2)))  # yaw, then pitch, roll
    np.testing.assert_allclose(float(evaluate.trunk_yaw(jnp.asarray(q))), yaw, atol=1e-6)


def test_velocity_stats_follow_a_turning_robot_synthetic():
  # Trial 0 walks at 1 m/s along its heading and turns at 0.5 rad/s from a heading near pi (so the yaw wraps);
  # trial 1 walks straight at (0.5, 0.2) m/s facing -x.
  steps, dt, w = 20, 0.1, 0.5
  t = np.arange(steps) * dt
  yaw = np.stack([np.angle(np.exp(1j * (3.0 + w * t))), np.full(steps, np.pi)], axis=1)
  velocity = np.zeros((steps, 2, 3))
  velocity[:, 0] = [1.0, 0.0, w]
  velocity[:, 1] = [0.5, 0.2, 0.0]
  trace = evaluate.Trace(velocity=velocity, torque=np.zeros((steps, 2, 12)), fall=np.zeros((steps, 2)),
                         feet_down=np.ones((steps, 2)), yaw=yaw, command=np.zeros((steps, 2, 3)))
  window = slice(10, steps)
  stats = evaluate._velocity_stats(trace, window, np.zeros((2, 3)), np.zeros((2, 3)), [0])
  turned = w * t[window]
  np.testing.assert_allclose(stats["heading"], [turned.mean(), 0.0], atol=1e-9)
  np.testing.assert_allclose(stats["start_velocity"][0], [np.cos(turned).mean(), np.sin(turned).mean()], atol=1e-9)
  np.testing.assert_allclose(stats["start_velocity"][1], [0.5, 0.2], atol=1e-9)
  np.testing.assert_allclose(stats["mean"][0], [1.0, 0.0, w])  # the heading-frame means are unchanged


def test_peak_rms_torque_synthetic():
  t = np.linspace(0.0, 1.0, 1000, endpoint=False)
  torque = np.zeros((1000, 2, 3))
  torque[:, 0, 0] = 10.0 * np.sin(2 * np.pi * 5 * t)  # RMS 10 / sqrt(2)
  torque[:, 0, 1] = 6.0  # RMS 6
  torque[:, 1, 2] = np.where(t < 0.25, 8.0, 0.0)  # RMS 8 * sqrt(0.25) = 4
  np.testing.assert_allclose(evaluate.peak_rms_torque(torque), [10.0 / np.sqrt(2), 4.0], rtol=1e-6)


def test_stepping_in_place_changes_only_the_gait_at_zero_command(policy, smoke_config):
  standing_config = policy.config.copy_and_resolve_references()
  standing_config.env.stand_when_still = True
  standing = policy._replace(config=standing_config)
  stepping = evaluate.stepping_in_place(standing)
  assert stepping.name == "smoke_step" and stepping.params is policy.params
  assert stepping.config.env.stand_when_still is False and standing.config.env.stand_when_still is True
  changed = {k for k in smoke_config.env if stepping.config.env[k] != standing.config.env[k]}
  assert changed == {"stand_when_still"}
  assert evaluate.evaluator(stepping.config).env.cfg.stand_when_still is False


def test_cli_rejects_unknown_protocol(policy):
  with pytest.raises(ValueError, match="Unknown protocol"):
    evaluate.run_protocol("nope", policy)


def test_cli_magnitudes_reach_robustness(policy, tmp_path, monkeypatch):
  monkeypatch.setattr(evaluate, "load_policy", lambda path, name=None: policy)
  evaluate.main(["--policy=smoke.npz", "--protocol=robustness", "--magnitudes=60", "--trials=2", "--duration_s=0.3",
                 f"--out={tmp_path}"])
  summary = json.loads((tmp_path / "robustness.json").read_text())
  assert summary["settings"]["magnitudes"] == [60.0] and summary["settings"]["trials"] == 2
  assert {t["force"] for t in summary["table"]} == {60.0}


@pytest.mark.parametrize("text, message", [("40,abc", "comma-separated numbers"), ("40,-5", "must be positive")])
def test_cli_rejects_bad_magnitudes(text, message, capsys):
  with pytest.raises(SystemExit):
    evaluate.main(["--policy=smoke.npz", "--protocol=robustness", f"--magnitudes={text}"])
  assert message in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [("0", "at least 1"), ("two", "not a whole number")])
def test_cli_rejects_bad_trials(text, message, capsys):
  with pytest.raises(SystemExit):
    evaluate.main(["--policy=smoke.npz", "--protocol=standing", f"--trials={text}"])
  assert message in capsys.readouterr().err


def test_heading_hold_in_the_compiled_rollout_matches_the_deploy_loop(policy):
  # 8 envs, 15 steps: the shared compiled rollout. A gain of 20 makes the fresh policy's small turns visible.
  ev = evaluate.evaluator(policy.config)
  held = evaluate.holding_heading(policy, 20.0)
  assert held.name == "smoke_hold20" and held.params is policy.params
  command = np.tile([[0.5, 0.0, 0.3]], (8, 1))
  schedule = evaluate.constant_schedule(np.tile([[1.0, 1.0, 1.0]], (8, 1)), command, np.zeros((8, 2)), np.zeros(8), 15)
  trace = ev.rollout(held.params, schedule, seed=0, heading_hold=held.heading_hold)
  # A deploy loop per env, fed the same headings: the reset one (evaluation starts facing +x), then each step's.
  headings = np.concatenate([np.zeros((1, 8)), trace.yaw[:-1]])
  max_yaw_rate = max(abs(x) for x in policy.config.env.command_yaw_rate)
  for env in range(8):
    deploy = inference.HeadingHold(20.0, ev.env.dt, max_yaw_rate)
    expected = np.array([deploy(command[env], h) for h in headings[:, env]])
    np.testing.assert_allclose(trace.command[:, env], expected, atol=1e-4)
  assert np.ptp(trace.command[..., 2]) > 0.05  # the hold did steer
  plain = ev.rollout(policy.params, schedule, seed=0)
  np.testing.assert_array_equal(plain.command, schedule.command)  # no hold: the schedule's command
  with pytest.raises(ValueError, match="gain must be finite and >= 0"):
    evaluate.holding_heading(policy, -1.0)
