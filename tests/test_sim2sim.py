"""sim2sim.py in plain MuJoCo on CPU, its video, and the key handling of play.py."""
import subprocess
import sys

import jax
import mujoco
import numpy as np
import pytest

from mjx_morl import export, networks, play, rewards, sim2sim
from mjx_morl.envs import t1
from mjx_morl.inference import NumpyPolicy, load_arrays

FIELDS = {"mean_velocity", "start_velocity", "heading_change", "force_velocity", "tracking_error", "compliance_error",
          "fell", "fall_time", "seconds", "min_height", "both_feet_down", "video"}


def _export_fresh(c, path):
  obs_size = t1.observation_sizes(c.env.history_length)
  nets = networks.make_networks(c.network, obs_size, 12, len(rewards.OBJECTIVES))
  export.export_policy(c, networks.init_params(nets, jax.random.PRNGKey(0), obs_size, 12), path)
  return path


@pytest.fixture(scope="module")
def exported(smoke_config, tmp_path_factory):
  """A freshly initialized policy, exported."""
  return _export_fresh(smoke_config, tmp_path_factory.mktemp("sim2sim") / "fresh.npz")


@pytest.fixture(scope="module")
def exported_standing(smoke_config, tmp_path_factory):
  """The same, as trained with env.stand_when_still=True."""
  c = smoke_config.copy_and_resolve_references()
  c.env.stand_when_still = True
  return _export_fresh(c, tmp_path_factory.mktemp("sim2sim") / "standing.npz")


@pytest.fixture(scope="module")
def holding_policy(exported):
  """The fresh policy with a zero output layer: it holds the default pose (targets = default_joint_pos)."""
  arrays, metadata = load_arrays(exported)
  last = len(metadata["layer_sizes"]["actor"]) - 2
  for p in ("kernel", "bias"):
    arrays[f"actor/hidden_{last}/{p}"] = np.zeros_like(arrays[f"actor/hidden_{last}/{p}"])
  return NumpyPolicy(arrays, metadata)


def test_fresh_policy_runs_and_reports(exported):
  policy = NumpyPolicy.load(exported)
  command, force = np.array([0.5, 0.0, 0.2]), (8.0, -4.0)
  result = sim2sim.run(policy, preference=(1.5, 0.5, 1.0), command=command, force=force, torque_z=2.0, seconds=1.0)
  assert set(result) == FIELDS
  assert 0 < result["seconds"] <= 1.0 + 1e-9
  assert result["fell"] == (result["fall_time"] is not None) == (result["seconds"] < 1.0 - 1e-9)
  for k in ("mean_velocity", "force_velocity", "tracking_error", "compliance_error"):
    assert result[k].shape == (3,) and np.all(np.isfinite(result[k]))
  np.testing.assert_allclose(result["tracking_error"], np.abs(result["mean_velocity"] - command))
  assert result["start_velocity"].shape == (2,) and np.all(np.isfinite(result["start_velocity"]))
  assert np.isfinite(result["heading_change"])
  np.testing.assert_allclose(result["compliance_error"], np.abs(result["mean_velocity"] - result["force_velocity"]))
  # k F turns with the heading, so its mean over the window is at most k |F|; k_tau tau_z is frame free.
  assert np.linalg.norm(result["force_velocity"][:2]) <= policy.force_to_velocity * np.linalg.norm(force) + 1e-9
  assert result["force_velocity"][2] == pytest.approx(policy.torque_to_yaw_rate * 2.0)


def test_pd_law_holds_the_home_pose(holding_policy):
  """Targets = default pose through the PD law keep the robot up for 1 s; a forward pull moves it forward."""
  still = sim2sim.run(holding_policy, seconds=1.0)
  pulled = sim2sim.run(holding_policy, force=(10.0, 0.0), seconds=1.0)
  assert not still["fell"] and still["seconds"] == pytest.approx(1.0)
  assert still["min_height"] > 0.55
  assert still["both_feet_down"] == 1.0  # holding the pose, it stands on both feet
  assert pulled["mean_velocity"][0] > still["mean_velocity"][0] + 0.1
  np.testing.assert_allclose(pulled["force_velocity"][:2], [0.3, 0.0], atol=0.01)  # k = 0.03 m/s per N, no yaw


def test_feet_down_sees_the_ground_contact_only(exported):
  model, data, ids = sim2sim.make_world(NumpyPolicy.load(exported), "flat")
  assert sim2sim.feet_down(data, ids).tolist() == [True, True]  # the home keyframe stands on the floor
  data.qpos[2] += 0.1
  mujoco.mj_forward(model, data)
  assert sim2sim.feet_down(data, ids).tolist() == [False, False]


def test_video(holding_policy, tmp_path):
  if sim2sim.gl_backend() is None:
    pytest.skip(f"no headless OpenGL backend ({', '.join(sim2sim.GL_BACKENDS)}) works on this machine")
  import imageio  # pylint: disable=import-outside-toplevel
  path = tmp_path / "run.mp4"
  result = sim2sim.run(holding_policy, command=(0.5, 0.0, 0.0), force=(0.0, 10.0), seconds=1.0, video=str(path),
                       video_size=(320, 180), video_fps=25.0)
  assert result["video"] == str(path) and path.stat().st_size > 1000
  frames = list(imageio.get_reader(str(path)).iter_data())
  steps = round(result["seconds"] / holding_policy.control_dt)
  assert len(frames) == len(range(0, steps, 2)) and frames[0].shape == (180, 320, 3)  # 25 fps of a 50 Hz loop
  assert np.ptp(frames[-1]) > 50  # an image, not a blank buffer


def test_a_force_that_follows_the_heading_turns_with_the_robot(holding_policy):
  # 10 N m spins the pose-holding robot about 1.2 rad in 1 s: k F then stays along the heading-frame x only when the
  # force turns with the trunk (up to the turn within one policy step, which the force follows a step late).
  run = lambda follows: sim2sim.run(holding_policy, force=(10.0, 0.0), torque_z=10.0, seconds=1.0,
                                    force_follows_heading=follows)
  world, following = run(False), run(True)
  assert not world["fell"] and not following["fell"]
  assert world["heading_change"] > 0.5 and following["heading_change"] > 0.5
  k_f = holding_policy.force_to_velocity * 10.0
  np.testing.assert_allclose(following["force_velocity"][:2], [k_f, 0.0], atol=0.1 * k_f)
  assert abs(world["force_velocity"][1]) > 0.2 * k_f


def test_summary_follows_a_turning_robot_synthetic():
  # 1 m/s along the heading while turning at 0.5 rad/s from a heading near pi (the yaw wraps), 20 steps of 0.1 s.
  t = np.arange(20) * 0.1
  yaws = list(np.angle(np.exp(1j * (3.0 + 0.5 * t))))
  velocities = [np.array([1.0, 0.0, 0.5])] * 20
  result = sim2sim._summary(velocities, [np.zeros(3)] * 20, yaws, [False] * 20, np.array([1.0, 0.0, 0.0]), None,
                            0.6, 0.1, None)
  turned = 0.5 * t[10:]
  np.testing.assert_allclose(result["heading_change"], 0.5 * t[-1], atol=1e-9)
  np.testing.assert_allclose(result["start_velocity"], [np.cos(turned).mean(), np.sin(turned).mean()], atol=1e-9)
  np.testing.assert_allclose(result["mean_velocity"], [1.0, 0.0, 0.5])


def test_cli_prints_report(exported):
  result = subprocess.run(
      [sys.executable, "-m", "mjx_morl.sim2sim", f"--policy={exported}", "--seconds=0.4", "--force=5,0",
       "--command=0.3,0,0"], capture_output=True, text=True, timeout=120)
  assert result.returncode == 0, result.stderr
  for text in ("mean velocity", "start frame", "heading turned", "tracking error", "compliance error", "fall",
               "N (world frame)"):
    assert text in result.stdout


@pytest.mark.parametrize("module, runner", [(sim2sim, "run"), (play, "play")])
@pytest.mark.parametrize("policy_fixture, flag, stands", [
    ("exported_standing", (), True), ("exported_standing", ("--step_in_place",), False),
    ("exported", (), False)])  # smoke_config, like configs/t1.py, trains stepping in place
def test_step_in_place_flag_runs_the_gait_clock_at_zero_command(request, monkeypatch, module, runner, policy_fixture,
                                                                 flag, stands):
  path = request.getfixturevalue(policy_fixture)
  seen = []
  monkeypatch.setattr(module, runner, lambda policy, *a, **k: seen.append(policy.stand_when_still))
  monkeypatch.setattr(sim2sim, "report", lambda *a: "")
  module.main([f"--policy={path}", *flag])
  assert seen == [stands]


def test_cli_reports_a_value_out_of_range_as_one_fatal_line(exported, capsys):
  with pytest.raises(SystemExit) as exit_info:
    sim2sim.main([f"--policy={exported}", "--seconds=-1"])
  assert exit_info.value.code == 1
  assert capsys.readouterr().err == "FATAL: seconds must be > 0, got -1.0\n"


def test_bad_terrain_and_seconds(exported):
  policy = NumpyPolicy.load(exported)
  with pytest.raises(ValueError, match="terrain"):
    sim2sim.run(policy, terrain="ice", seconds=0.1)
  with pytest.raises(ValueError, match="seconds"):
    sim2sim.run(policy, seconds=0.0)


# ------------------------------------------------------------------------------------------------ play
RANGE = {"v_x": (-1.0, 1.0), "v_y": (-0.6, 0.6), "w_z": (-1.0, 1.0)}
START = play.Controls(command=(0.0, 0.0, 0.0), preference=(1.0, 1.0, 1.5))


@pytest.mark.parametrize("key, command", [
    ("up", (0.1, 0.0, 0.0)), ("w", (0.1, 0.0, 0.0)), ("down", (-0.1, 0.0, 0.0)), ("s", (-0.1, 0.0, 0.0)),
    ("left", (0.0, 0.1, 0.0)), ("a", (0.0, 0.1, 0.0)), ("right", (0.0, -0.1, 0.0)), ("d", (0.0, -0.1, 0.0)),
    ("q", (0.0, 0.0, 0.2)), ("e", (0.0, 0.0, -0.2)),
])
def test_command_keys(key, command):
  after = play.apply_key(START, play.KEYS[key], RANGE)
  np.testing.assert_allclose(after.command, command)
  assert after.preference == START.preference


def test_command_keys_stop_at_the_training_range_and_space_stops():
  controls = START
  for _ in range(20):
    controls = play.apply_key(controls, play.KEYS["up"], RANGE)
    controls = play.apply_key(controls, play.KEYS["right"], RANGE)
  assert controls.command == (1.0, -0.6, 0.0)
  assert play.apply_key(controls, play.KEYS["space"], RANGE).command == (0.0, 0.0, 0.0)
  assert play.apply_key(controls, ord("Z"), RANGE) == controls  # unbound


def test_preference_keys_stay_on_the_simplex():
  controls = START
  for key, w_c in (("plus", 1.25), ("keypad_plus", 1.5), ("minus", 1.25), ("keypad_minus", 1.0)):
    controls = play.apply_key(controls, play.KEYS[key], RANGE)
    assert controls.preference == pytest.approx((w_c, 2.0 - w_c, 1.5))
  for _ in range(10):
    controls = play.apply_key(controls, play.KEYS["minus"], RANGE)
  assert controls.preference == pytest.approx((0.0, 2.0, 1.5))
  assert controls.command == START.command


def test_key_bindings_are_printed_for_every_key():
  for text in ("up", "down", "left", "right", "Q / E", "space", "ctrl + right-drag", "w_c"):
    assert text in play.KEY_BINDINGS


def test_heading_hold_steers_against_a_turn(holding_policy, monkeypatch):
  # 10 N m spins the pose-holding robot (it ignores its command): the hold's yaw-rate command steers back, clipped.
  seen, step = [], sim2sim.control_step

  def recording(model, data, ids, policy, command, preference):
    _, to_heading = sim2sim.heading_velocity(data, ids)
    seen.append((sim2sim.heading_of(to_heading), np.array(command)))
    step(model, data, ids, policy, command, preference)

  monkeypatch.setattr(sim2sim, "control_step", recording)
  result = sim2sim.run(holding_policy, command=(0.5, 0.0, 0.0), force=(10.0, 0.0), torque_z=10.0, seconds=1.0,
                       heading_hold=2.0)
  assert result["heading_change"] > 0.5
  for heading, command in seen:
    np.testing.assert_allclose(command, [0.5, 0.0, np.clip(-2.0 * heading, -1.0, 1.0)], atol=1e-9)
  assert seen[-1][1][2] == -1.0


def test_cli_refuses_a_negative_heading_hold_gain(exported, capsys):
  with pytest.raises(SystemExit) as exit_info:
    sim2sim.main([f"--policy={exported}", "--seconds=0.1", "--heading_hold=-1"])
  assert exit_info.value.code == 1
  assert "FATAL: heading-hold gain must be finite and >= 0" in capsys.readouterr().err


@pytest.mark.parametrize("module, runner", [(sim2sim, "run"), (play, "play")])
def test_heading_hold_flag_reaches_the_loop(exported, monkeypatch, module, runner):
  seen = []
  monkeypatch.setattr(module, runner, lambda policy, *a, **k: seen.append(k["heading_hold"]))
  monkeypatch.setattr(sim2sim, "report", lambda *a: "")
  module.main([f"--policy={exported}"])
  module.main([f"--policy={exported}", "--heading_hold=2.5"])
  assert seen == [0.0, 2.5]
