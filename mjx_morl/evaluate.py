"""The paper's experiments (Sec. IV) as batched evaluation protocols, with their Pareto metrics, plus `release`
(coming to rest after a force is released) and `standing` (standing still at zero command), which the paper does
not measure.

    python -m mjx_morl.evaluate --workdir=DIR | --policy=FILE.npz --protocol=NAME [--out=DIR]
        [--baseline=DIR|FILE.npz] [--trials=N] [--magnitudes=N,N,...] [--duration_s=S] [--steady_s=S] [--seed=N]
        [--step_in_place] [--heading_hold=K]

Every protocol puts all its trials of one policy in one batch of vmapped MJX envs (flat ground, `evaluation=True`:
no randomization, pushes or resampling) and runs them with one jitted `lax.scan` over a per-step schedule of
conditions (preference, command, world force (F_x, F_y), yaw torque) written into the envs with
`set_conditions` before every policy step. The batch is padded to a multiple of `BATCH_MULTIPLE` so protocols of
similar size share one compiled rollout. The baseline (`--baseline`) runs the same schedule as its own batch.

A policy is always fed the preference it was trained for when its config is not `env.mode=morl` (baseline:
(2, 0, 1), SORL: (1, 1, 1), fixed: `env.fixed_preference`), so a sweep over preferences collapses to one point.

Measured per step, as the env reports them: the base velocity (v_x, v_y, w_z) in the heading frame (unfiltered),
the motor torque (mean over the step's physics substeps) and falls (trunk below `env.terminate_height`); and the
trunk's heading. Forces are held in the world frame, so a robot that turns away from a pull meets less of it along
its heading: the velocity rows also give the heading (relative to the trial's first step) and the planar velocity in
that first step's frame (the world frame: evaluation envs start facing +x), averaged over the steady window.
`--heading_hold=K` drives every policy through the deploy loop's `inference.HeadingHold` (gain K, (rad/s)/rad):
the yaw-rate command it sees steers back to the heading the schedule's command implies.

Pareto points are maximized objectives: (-MSE_c, -MSE_f) of one trial for the velocity protocols, where MSE_c is the
mean over the steady window of the squared error to the command and MSE_f the same to the force-equivalent velocity
k F (k_tau tau for yaw); fallen trials are left off the front. The reference point of such a front is (-2 g, -2 g),
g the largest squared gap |v_c - k F|^2 between the two targets among its trials (1 when all gaps are 0). Robustness
points are (success rate, -peak RMS torque) per preference setting, reference (0, -max torque limit).
"""
import argparse
import csv
import functools
import inspect
import json
import pathlib
from typing import NamedTuple

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from flax import struct
from scipy import stats

from mjx_morl import cli, evaluation_plots, inference, networks, pareto, preferences, start_frame
from mjx_morl.envs.t1 import T1Env

PROTOCOLS = ("tradeoff", "orthogonal", "switching", "robustness", "compliance", "release", "standing")
BATCH_MULTIPLE = 8
EUM_WEIGHTS = 11  # evenly spaced 2-D weights for the expected utility
TRADEOFF_WEIGHTS = tuple(np.round(np.arange(0.0, 2.01, 0.1), 1))  # w_c; w_f = 2 - w_c
ROBUSTNESS_SETTINGS = {"MORL-c": (2.0, 0.0, 1.0), "MORL-m": (1.0, 1.0, 1.0), "MORL-f": (0.0, 2.0, 1.0)}
SWITCHING_CONDITIONS = {  # name -> (command (v_x, v_y, w_z), force (F_x, F_y), torque_z, tracked component)
    "command v_x = 1.0 m/s": ((1.0, 0.0, 0.0), (0.0, 0.0), 0.0, 0),
    "force F_x = 20 N": ((0.0, 0.0, 0.0), (20.0, 0.0), 0.0, 0),
    "command w_z = 1.0 rad/s": ((0.0, 0.0, 1.0), (0.0, 0.0), 0.0, 2),
    "torque tau_z = 5 N m": ((0.0, 0.0, 0.0), (0.0, 0.0), 5.0, 2),
}
COMPONENTS = ("v_x", "v_y", "w_z")


class Policy(NamedTuple):
  """A policy to evaluate: its training config (env, reward, perturb, network sections) and parameters; the gain
  of the heading hold it is driven through (0: none, see `holding_heading`)."""
  config: ml_collections.ConfigDict
  params: networks.PolicyParams
  name: str = "policy"
  heading_hold: float = 0.0


@struct.dataclass
class Conditions:
  """Trial conditions; a schedule has leading axes [T, B]."""
  preference: jax.Array  # [..., 3] (w_c, w_f, w_r)
  command: jax.Array  # [..., 3] (v_x, v_y, w_z), heading frame
  force: jax.Array  # [..., 2] (F_x, F_y) N, world frame
  torque_z: jax.Array  # [...] N m


@struct.dataclass
class Trace:
  """What a rollout records, [T, B, ...]."""
  velocity: jax.Array  # [T, B, 3] (v_x, v_y, w_z) heading frame, after the step
  torque: jax.Array  # [T, B, 12] N m, motor torque of each step (mean over its substeps)
  fall: jax.Array  # [T, B] 1.0 where the robot is down (or the physics diverged) after the step
  feet_down: jax.Array  # [T, B] 1.0 where both feet touch the ground after the step
  yaw: jax.Array  # [T, B] rad, the trunk's heading in the world frame after the step, in (-pi, pi]
  command: jax.Array  # [T, B, 3] the command the policy saw at the step (the schedule's, or the heading hold's)


# ------------------------------------------------------------------------------------------- loading
def load_policy(path: str, name: str | None = None) -> Policy:
  """A training workdir (latest checkpoint) or an exported `.npz`."""
  p = pathlib.Path(path)
  if p.suffix == ".npz":
    from mjx_morl import export  # pylint: disable=import-outside-toplevel
    config, params = export.load_params(str(p))
  else:
    from mjx_morl import checkpoint  # pylint: disable=import-outside-toplevel
    config, params = checkpoint.restore_policy(str(p), step=None)
  return Policy(config=config, params=params, name=name or p.stem)


def stepping_in_place(policy: Policy) -> Policy:
  """`policy` with its gait clock running at zero command too (`env.stand_when_still=False`), named `<name>_step`.

  A policy trained standing at zero command steps in place when its gait clock runs, so a pull can lead it.
  """
  config = policy.config.copy_and_resolve_references()
  config.env.stand_when_still = False
  return policy._replace(config=config, name=f"{policy.name}_step")


def holding_heading(policy: Policy, gain: float) -> Policy:
  """`policy` driven through a heading hold of `gain` ((rad/s)/rad, `inference.HeadingHold`), named
  `<name>_hold<gain>`: its yaw-rate command steers back to the heading the schedule's command implies."""
  return policy._replace(heading_hold=inference.heading_hold_gain(gain), name=f"{policy.name}_hold{gain:g}")


def init_policy(config, seed: int = 0, name: str = "init") -> Policy:
  """Freshly initialized parameters for `config` (tests, smoke notebooks)."""
  ev = evaluator(config)
  params = networks.init_params(ev.nets, jax.random.PRNGKey(seed), ev.env.observation_size, ev.env.action_size)
  return Policy(config=config, params=params, name=name)


# ------------------------------------------------------------------------------------------ rollouts
def _sections_key(config) -> str:
  sections = {k: config[k].to_dict() for k in ("env", "reward", "perturb", "network")}
  sections["env"]["terrain"] = "flat"
  return json.dumps(sections, sort_keys=True)


def evaluator(config) -> "Evaluator":
  """The (cached) evaluation env, networks and compiled rollout for a policy config."""
  return _evaluator(_sections_key(config))


@functools.lru_cache(maxsize=8)
def _evaluator(key: str) -> "Evaluator":
  return Evaluator(ml_collections.ConfigDict(json.loads(key)))


class Evaluator:
  """Evaluation env + networks of one config, and `rollout(params, schedule) -> Trace` (numpy)."""

  def __init__(self, config):
    c = config
    self.config = c
    self.env = T1Env(c.env, c.reward, c.perturb, evaluation=True)
    e = self.env
    self.nets = networks.make_networks(c.network, e.observation_size, e.action_size, e.num_objectives)
    # Policies not trained over preferences only know their own.
    trained = preferences.constant(c.env.mode, c.env.fixed_preference)
    self.fixed_preference = None if trained is None else np.asarray(trained, np.float32)
    self._rollout_jit = jax.jit(self._rollout)

  def preferences(self, sweep) -> np.ndarray:
    """[P, 3] the sweep for a MORL policy; the trained preference alone otherwise."""
    sweep = np.asarray(sweep, np.float32).reshape(-1, 3)
    return sweep if self.fixed_preference is None else self.fixed_preference[None]

  def rollout(self, params: networks.PolicyParams, schedule: Conditions, seed: int = 0,
              heading_hold: float = 0.0) -> Trace:
    """Runs B envs for T steps under `schedule` ([T, B] numpy) and returns the trace as numpy [T, B, ...];
    `heading_hold` > 0 passes each command through a heading hold of that gain (one compiled rollout for all)."""
    batch = schedule.torque_z.shape[1]
    padded = -(-batch // BATCH_MULTIPLE) * BATCH_MULTIPLE
    pad = lambda x: np.pad(x, [(0, 0), (0, padded - batch)] + [(0, 0)] * (x.ndim - 2), mode="edge")
    schedule = jax.tree.map(lambda x: jnp.asarray(pad(np.asarray(x, np.float32))), schedule)
    if self.fixed_preference is not None:
      schedule = schedule.replace(preference=jnp.broadcast_to(self.fixed_preference, schedule.preference.shape))
    trace = jax.device_get(self._rollout_jit(params, schedule, jax.random.PRNGKey(seed), jnp.float32(heading_hold)))
    return jax.tree.map(lambda x: np.asarray(x)[:, :batch], trace)

  def _rollout(self, params, schedule: Conditions, rng, heading_hold) -> Trace:
    env = self.env
    state = jax.vmap(env.reset)(jax.random.split(rng, schedule.torque_z.shape[1]))
    set_conditions = jax.vmap(env.set_conditions)
    max_yaw_rate = max(abs(x) for x in env.cfg.command_yaw_rate)

    def step(carry, cond: Conditions):
      state, target, heading = carry  # [B] the heading the commands so far imply, and the trunk's
      yaw_rate = inference.held_yaw_rate(cond.command[:, 2], target, heading, heading_hold, max_yaw_rate, xp=jnp)
      command = cond.command.at[:, 2].set(jnp.where(heading_hold > 0, yaw_rate, cond.command[:, 2]))
      state = set_conditions(state, cond.preference, command, cond.force, cond.torque_z)
      action = networks.deterministic_action(self.nets, params, state.obs)
      state = jax.vmap(env.step)(state, action)
      fall = jnp.maximum(state.metrics["env/fall"], state.metrics["env/nan"])
      feet_down = jnp.min(jax.vmap(env.feet_contact)(state.data), axis=-1)
      yaw = trunk_yaw(state.data.qpos[:, 3:7])  # the free joint's quaternion
      trace = Trace(velocity=state.velocity, torque=state.torque, fall=fall, feet_down=feet_down, yaw=yaw,
                    command=command)
      return (state, target + cond.command[:, 2] * env.dt, yaw), trace

    start = trunk_yaw(state.data.qpos[:, 3:7])
    _, trace = jax.lax.scan(step, (state, start, start), schedule)
    return trace


def trunk_yaw(quat: jax.Array) -> jax.Array:
  """[...] heading (rad) of unit quaternions [..., 4] (w, x, y, z): the angle of the body x axis in the ground plane,
  as the env's heading frame."""
  w, x, y, z = (quat[..., i] for i in range(4))
  return jnp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def peak_rms_torque(torque: np.ndarray) -> np.ndarray:
  """[B] max over joints of the per-joint RMS over time of `torque` [T, B, J]."""
  return np.sqrt(np.mean(np.square(torque), axis=0)).max(axis=-1)


def constant_schedule(preference, command, force, torque_z, steps: int) -> Conditions:
  """Per-trial conditions [B, ...] held for `steps` steps: a [T, B] schedule."""
  arrays = [np.asarray(x, np.float32) for x in (preference, command, force, torque_z)]
  return Conditions(*[np.broadcast_to(x, (steps,) + x.shape).copy() for x in arrays])


def _steps(seconds: float, dt: float) -> int:
  return max(1, int(round(seconds / dt)))


def _steady_window(steps: int, steady_s: float, dt: float) -> slice:
  """The last `steady_s` of a trial of `steps` steps (all of it when shorter)."""
  return slice(steps - min(_steps(steady_s, dt), steps), steps)


# ---------------------------------------------------------------------------------- trial statistics
def _velocity_stats(trace: Trace, window: slice, command, target_f, components) -> dict:
  """Per trial [B]: steady means of the components, MSE to the command and to k F, falls; the steady means of the
  heading relative to the first step and of the planar velocity in the first step's frame.

  Args:
    window: the steady steps. command, target_f: [B, 3]. components: indices of (v_x, v_y, w_z) compared.
  """
  v = trace.velocity[window][..., components]  # [W, B, C]
  mse = lambda target: np.mean(np.sum(np.square(v - np.asarray(target)[None, :, components]), axis=-1), axis=0)
  turned, planar = start_frame.turn_and_velocity(trace.velocity, trace.yaw)
  return dict(mean=trace.velocity[window].mean(axis=0), mse_command=mse(command), mse_force=mse(target_f),
              fell=trace.fall.max(axis=0) > 0, heading=turned[window].mean(axis=0),
              start_velocity=planar[window].mean(axis=0))


def _front_metrics(condition: str, points: np.ndarray, gaps: np.ndarray) -> dict:
  """Pareto metrics of (-MSE_c, -MSE_f) points [N, 2]; reference (-2 g, -2 g), g the largest squared gap."""
  g = float(np.max(gaps)) if len(gaps) and np.max(gaps) > 0 else 1.0
  return _metrics(condition, points, np.array([-2.0 * g, -2.0 * g]))


def _metrics(condition: str, points: np.ndarray, ref: np.ndarray) -> dict:
  points = np.asarray(points, np.float64).reshape(-1, len(ref))
  front = pareto.pareto_front(points)
  return dict(condition=condition, reference_point=ref.tolist(), num_points=int(len(points)),
              cardinality=int(len(front)), hypervolume=pareto.hypervolume(points, ref),
              expected_utility=pareto.expected_utility(points, pareto.equally_spaced_weights(len(ref), EUM_WEIGHTS)),
              front=front.tolist())


def _velocity_fronts(rows: list[dict], role: str) -> list[dict]:
  """One front per condition of a role's rows, fallen trials left off."""
  out = []
  for condition in dict.fromkeys(r["condition"] for r in rows if r["policy"] == role):
    trials = [r for r in rows if r["policy"] == role and r["condition"] == condition]
    points = np.array([[-r["mse_command"], -r["mse_force"]] for r in trials if not r["fell"]])
    out.append(_front_metrics(condition, points, np.array([r["target_gap_sq"] for r in trials])))
  return out


def _policies(policy: Policy, baseline: Policy | None) -> dict:
  return {"policy": policy} if baseline is None else {"policy": policy, "baseline": baseline}


# ----------------------------------------------------------------------------------------- reports
class Report(NamedTuple):
  """A protocol's results: CSV tables (name -> rows), the JSON summary, figures (name -> Figure), markdown."""
  protocol: str
  tables: dict
  summary: dict
  figures: dict
  markdown: dict


def write_report(report: Report, out_dir) -> list[pathlib.Path]:
  """Writes `<name>.csv` per table, `<protocol>.json`, `<name>.png` per figure and `<name>.md`; returns the paths."""
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  paths = []
  for name, rows in report.tables.items():
    paths.append(out / f"{name}.csv")
    with open(paths[-1], "w", newline="") as f:
      writer = csv.DictWriter(f, fieldnames=list(rows[0]))
      writer.writeheader()
      writer.writerows(rows)
  paths.append(out / f"{report.protocol}.json")
  paths[-1].write_text(json.dumps(_jsonable(report.summary), indent=2, allow_nan=False))
  for name, fig in report.figures.items():
    paths.append(out / f"{name}.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
  for name, text in report.markdown.items():
    paths.append(out / f"{name}.md")
    paths[-1].write_text(text)
  return paths


def _jsonable(x):
  """Numpy scalars to Python, NaN to None (strict JSON)."""
  if isinstance(x, dict):
    return {k: _jsonable(v) for k, v in x.items()}
  if isinstance(x, (list, tuple)):
    return [_jsonable(v) for v in x]
  if isinstance(x, (np.generic, float)):
    x = x.item() if isinstance(x, np.generic) else x
    return None if isinstance(x, float) and not np.isfinite(x) else x
  return x


def _row(role, condition, pref, stats, i, **extra) -> dict:
  return dict(policy=role, condition=condition, w_c=float(pref[0]), w_f=float(pref[1]), w_r=float(pref[2]), **extra,
              mean_v_x=float(stats["mean"][i, 0]), mean_v_y=float(stats["mean"][i, 1]),
              mean_w_z=float(stats["mean"][i, 2]), mean_heading=float(stats["heading"][i]),
              mean_v_x_start=float(stats["start_velocity"][i, 0]), mean_v_y_start=float(stats["start_velocity"][i, 1]),
              mse_command=float(stats["mse_command"][i]), mse_force=float(stats["mse_force"][i]),
              fell=bool(stats["fell"][i]))


# -------------------------------------------------------------------------------------- trade-off
def tradeoff(policy: Policy, baseline: Policy | None = None, *, weights=TRADEOFF_WEIGHTS, forces=(10.0, 20.0, 30.0),
             torques=(3.0, 5.0, 7.0), command=1.0, yaw_command=1.0, w_r=1.0, duration_s=5.0, steady_s=3.0,
             seed=0) -> Report:
  """The opposite setting: forward command v_x against backward forces, yaw command against opposing torques."""
  setups = ([(f"force {f:g} N", (command, 0.0, 0.0), (-f, 0.0), 0.0, 0) for f in forces]
            + [(f"torque {t:g} N m", (0.0, 0.0, yaw_command), (0.0, 0.0), -t, 2) for t in torques])
  sweep = [(w, 2.0 - w, w_r) for w in weights]
  rows = []
  for role, pol in _policies(policy, baseline).items():
    rows += _run_constant(pol, role, setups, sweep, duration_s, steady_s, seed)
  summary = dict(
      protocol="tradeoff", settings=dict(weights=list(weights), forces=list(forces), torques=list(torques),
                                         command=command, yaw_command=yaw_command, w_r=w_r, duration_s=duration_s,
                                         steady_s=steady_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()},
      falls={role: int(sum(r["fell"] for r in rows if r["policy"] == role)) for role in _policies(policy, baseline)},
      pareto={role: _velocity_fronts(rows, role) for role in _policies(policy, baseline)})
  return Report("tradeoff", {"tradeoff": rows}, summary, {"tradeoff": evaluation_plots.tradeoff(rows, setups)}, {})


def _run_constant(pol: Policy, role, setups, sweep, duration_s, steady_s, seed, trace_rows=False):
  """All (preference, setup) pairs of constant conditions as one batch; trial rows (and optional trace rows).

  setups: (condition name, command [3], force [2], torque_z, tracked component) per setup.
  """
  ev = evaluator(pol.config)
  k, k_tau = pol.config.perturb.force_to_velocity, pol.config.perturb.torque_to_yaw_rate
  trials = [(p, s) for p in ev.preferences(sweep) for s in setups]
  command = np.array([s[1] for _, s in trials], np.float32)
  force = np.array([s[2] for _, s in trials], np.float32)
  torque = np.array([s[3] for _, s in trials], np.float32)
  target_f = np.concatenate([k * force, k_tau * torque[:, None]], axis=1)
  steps = _steps(duration_s, ev.env.dt)
  trace = ev.rollout(pol.params, constant_schedule([p for p, _ in trials], command, force, torque, steps), seed,
                     pol.heading_hold)
  window = _steady_window(steps, steady_s, ev.env.dt)
  rows, stats_of = [], {}
  for i, (p, s) in enumerate(trials):
    components = [0, 1] if s[4] == "planar" else [s[4]]
    if tuple(components) not in stats_of:
      stats_of[tuple(components)] = _velocity_stats(trace, window, command, target_f, components)
    stats = stats_of[tuple(components)]
    gap = float(np.sum(np.square(command[i, components] - target_f[i, components])))
    rows.append(_row(role, s[0], p, stats, i, target_command=_fmt(command[i, components]),
                     target_force=_fmt(target_f[i, components]), target_gap_sq=gap))
  if not trace_rows:
    return rows
  return rows, [dict(policy=role, condition=s[0], w_c=float(p[0]), t=round((j + 1) * ev.env.dt, 4),
                     v_x=float(trace.velocity[j, i, 0]), v_y=float(trace.velocity[j, i, 1]),
                     w_z=float(trace.velocity[j, i, 2]))
                for i, (p, s) in enumerate(trials) for j in range(steps)]


def _fmt(x) -> str:
  return " ".join(f"{v:.4g}" for v in np.atleast_1d(x))


# ------------------------------------------------------------------------------------- orthogonal
def orthogonal(policy: Policy, baseline: Policy | None = None, *, weights=TRADEOFF_WEIGHTS, force=30.0,
               command=1.0, w_r=1.0, duration_s=5.0, steady_s=3.0, seed=0) -> Report:
  """Forward command v_x with a lateral force +F_y: planar MSEs, v_x and v_y over time."""
  setups = [(f"lateral force {force:g} N", (command, 0.0, 0.0), (0.0, force), 0.0, "planar")]
  sweep = [(w, 2.0 - w, w_r) for w in weights]
  rows, traces = [], []
  for role, pol in _policies(policy, baseline).items():
    r, t = _run_constant(pol, role, setups, sweep, duration_s, steady_s, seed, trace_rows=True)
    rows, traces = rows + r, traces + t
  summary = dict(
      protocol="orthogonal", settings=dict(weights=list(weights), force_y=force, command=command, w_r=w_r,
                                           duration_s=duration_s, steady_s=steady_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()},
      falls={role: int(sum(r["fell"] for r in rows if r["policy"] == role)) for role in _policies(policy, baseline)},
      pareto={role: _velocity_fronts(rows, role) for role in _policies(policy, baseline)})
  return Report("orthogonal", {"orthogonal": rows, "orthogonal_traces": traces}, summary,
                {"orthogonal": evaluation_plots.orthogonal(rows, traces)}, {})


# -------------------------------------------------------------------------------------- switching
def switching(policy: Policy, baseline: Policy | None = None, *, patterns=((2.0, 0.0, 2.0), (0.0, 2.0, 0.0)),
              conditions=tuple(SWITCHING_CONDITIONS), w_r=1.0, duration_s=12.0, steady_s=2.0, seed=0) -> Report:
  """w_c switched online (equal segments over `duration_s`), under one constant condition at a time.

  Each pattern (w_c per segment, w_f = 2 - w_c) runs under each condition of `SWITCHING_CONDITIONS`; the
  statistics are over the last `steady_s` of every segment.
  """
  rows, traces = [], []
  for role, pol in _policies(policy, baseline).items():
    r, t = _run_switching(pol, role, patterns, conditions, w_r, duration_s, steady_s, seed)
    rows, traces = rows + r, traces + t
  summary = dict(
      protocol="switching", settings=dict(patterns=[list(p) for p in patterns], conditions=list(conditions), w_r=w_r,
                                          duration_s=duration_s, steady_s=steady_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()},
      falls={role: int(sum(r["fell"] for r in rows if r["policy"] == role and r["segment"] == 0))
             for role in _policies(policy, baseline)},
      pareto={role: _velocity_fronts(rows, role) for role in _policies(policy, baseline)})
  return Report("switching", {"switching": rows, "switching_traces": traces}, summary,
                {"switching": evaluation_plots.switching(
                    traces, {c: COMPONENTS[SWITCHING_CONDITIONS[c][3]] for c in conditions})}, {})


def _run_switching(pol: Policy, role, patterns, conditions, w_r, duration_s, steady_s, seed):
  ev = evaluator(pol.config)
  k, k_tau = pol.config.perturb.force_to_velocity, pol.config.perturb.torque_to_yaw_rate
  steps = _steps(duration_s, ev.env.dt)
  trials = [(p, c) for p in range(len(patterns)) for c in conditions]
  # [T, B, 3] preference: each pattern's w_c held for an equal share of the steps.
  segment_of_step = np.minimum(np.arange(steps) * len(patterns[0]) // steps, len(patterns[0]) - 1)
  w_c = np.array([[patterns[p][s] for p, _ in trials] for s in segment_of_step], np.float32)
  pref = np.stack([w_c, 2.0 - w_c, np.full_like(w_c, w_r)], axis=-1)
  cond = [SWITCHING_CONDITIONS[c] for _, c in trials]
  command, force, torque = (np.array([x[i] for x in cond], np.float32) for i in range(3))
  base = constant_schedule(pref[0], command, force, torque, steps)
  trace = ev.rollout(pol.params, base.replace(preference=pref), seed, pol.heading_hold)
  if ev.fixed_preference is not None:  # what the policy is actually fed
    pref = np.broadcast_to(ev.fixed_preference, pref.shape)
  target_f = np.concatenate([k * force, k_tau * torque[:, None]], axis=1)
  rows = []
  for s in range(len(patterns[0])):
    idx = np.flatnonzero(segment_of_step == s)
    window = slice(idx[-1] + 1 - min(_steps(steady_s, ev.env.dt), len(idx)), idx[-1] + 1)
    for i, (p, c) in enumerate(trials):
      comp = [cond[i][3]]
      stats = _velocity_stats(trace, window, command, target_f, comp)
      gap = float(np.sum(np.square(command[i, comp] - target_f[i, comp])))
      rows.append(_row(role, c, pref[idx[0], i], stats, i, pattern=_fmt(patterns[p]), segment=s, target_command=_fmt(command[i, comp]),
                       target_force=_fmt(target_f[i, comp]), target_gap_sq=gap))
  traces = [dict(policy=role, condition=c, pattern=_fmt(patterns[p]), t=round((j + 1) * ev.env.dt, 4),
                 w_c=float(pref[j, i, 0]),
                 v_x=float(trace.velocity[j, i, 0]), v_y=float(trace.velocity[j, i, 1]),
                 w_z=float(trace.velocity[j, i, 2]), fall=float(trace.fall[j, i]))
            for i, (p, c) in enumerate(trials) for j in range(steps)]
  return rows, traces


# ------------------------------------------------------------------------------------- robustness
def robustness(policy: Policy, baseline: Policy | None = None, *, magnitudes=(30.0, 40.0, 50.0), trials=20,
               settings=ROBUSTNESS_SETTINGS, command=(0.0, 0.0, 0.0), duration_s=20.0, period_s=5.0, impulse_s=1.0,
               seed=0) -> Report:
  """Table II: a force of fixed magnitude and random horizontal direction for `impulse_s` at every multiple of
  `period_s` (5, 10, 15 s of a 20 s trial), standing command by default; success rate and peak RMS joint torque.

  The directions are drawn once from `seed` and shared by every policy and setting (paired trials).
  """
  rows = []
  for role, pol in _policies(policy, baseline).items():
    label = "baseline" if role == "baseline" else pol.name
    if evaluator(pol.config).fixed_preference is None:
      named = {k if role == "policy" else f"{label} {k}": v for k, v in settings.items()}
    else:
      named = {label: None}
    rows += _run_robustness(pol, role, named, magnitudes, trials, command, duration_s, period_s, impulse_s, seed)
  table = _robustness_table(rows, magnitudes)
  ref = np.array([0.0, -float(np.max(evaluator(policy.config).env.torque_limit))])
  fronts = {}
  for role in _policies(policy, baseline):
    fronts[role] = [_metrics(f"{m:g} N", np.array([[t["success_rate"], -t["peak_torque"]] for t in table
                                                   if t["role"] == role and t["force"] == m and t["successes"]]), ref)
                    for m in magnitudes]
  summary = dict(
      protocol="robustness", settings=dict(magnitudes=list(magnitudes), trials=trials,
                                           preferences={k: list(v) for k, v in settings.items()}, command=list(command),
                                           duration_s=duration_s, period_s=period_s, impulse_s=impulse_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()}, table=table, pareto=fronts)
  md = _robustness_markdown(table, magnitudes)
  table_rows = [{k: v for k, v in t.items() if k != "role"} for t in table]
  return Report("robustness", {"robustness": rows, "robustness_table": table_rows}, summary,
                {"robustness": evaluation_plots.robustness(table, magnitudes)}, {"robustness_table": md})


def _run_robustness(pol, role, named, magnitudes, trials, command, duration_s, period_s, impulse_s, seed):
  ev = evaluator(pol.config)
  steps = _steps(duration_s, ev.env.dt)
  onsets = [_steps(t, ev.env.dt) for t in np.arange(period_s, duration_s - 1e-9, period_s)]
  angles = np.random.default_rng(seed).uniform(0, 2 * np.pi, (len(magnitudes), trials, max(len(onsets), 1)))
  batch = [(name, m, j) for name in named for m in range(len(magnitudes)) for j in range(trials)]
  force = np.zeros((steps, len(batch), 2), np.float32)
  for i, (_, m, j) in enumerate(batch):
    for n, onset in enumerate(onsets):
      a = angles[m, j, n]
      force[onset:onset + _steps(impulse_s, ev.env.dt), i] = magnitudes[m] * np.array([np.cos(a), np.sin(a)])
  pref = np.array([named[name] if named[name] is not None else (0.0, 0.0, 0.0) for name, _, _ in batch], np.float32)
  base = constant_schedule(pref, np.broadcast_to(command, (len(batch), 3)), force[0], np.zeros(len(batch)), steps)
  trace = ev.rollout(pol.params, base.replace(force=force), seed, pol.heading_hold)
  peak = peak_rms_torque(trace.torque)
  fell = trace.fall.max(axis=0) > 0
  return [dict(policy=role, setting=name, force=float(magnitudes[m]), trial=j, success=bool(not fell[i]),
               peak_rms_torque=float(peak[i])) for i, (name, m, j) in enumerate(batch)]


def _robustness_table(rows, magnitudes) -> list[dict]:
  """Per (setting, magnitude): success rate with its Wilson 95 % interval; mean / std (ddof 0) of the peak RMS
  torque over successes; and, for the policy beside a baseline, the paired trials (trial j is the same push
  sequence for both) that only one of them survived, with the exact McNemar p-value of that split."""
  table = []
  for m in magnitudes:
    groups = evaluation_plots.group_by([r for r in rows if r["force"] == m], ("policy", "setting"))
    for (role, setting), trials in groups.items():
      ok = np.array([t["peak_rms_torque"] for t in trials if t["success"]])
      interval = stats.binomtest(len(ok), len(trials)).proportion_ci(method="wilson")
      # A fixed-preference baseline has one setting, "baseline"; a MORL one is run at each named setting.
      base = groups.get(("baseline", "baseline"), groups.get(("baseline", f"baseline {setting}")))
      table.append(dict(role=role, setting=setting, force=float(m), trials=len(trials), successes=len(ok),
                        success_rate=len(ok) / len(trials), success_low=float(interval.low),
                        success_high=float(interval.high), peak_torque=float(ok.mean()) if len(ok) else float("nan"),
                        std=float(ok.std()) if len(ok) else float("nan"),
                        **_paired(trials, base if role == "policy" else None)))
  return table


def _paired(trials, baseline_trials) -> dict:
  """Trials only `trials` survived, only the baseline survived, and the two-sided exact McNemar p (None alone)."""
  if baseline_trials is None:
    return dict(only_policy=None, only_baseline=None, paired_p=None)
  theirs = {t["trial"]: t["success"] for t in baseline_trials}
  mine = {t["trial"]: t["success"] for t in trials}
  only_policy = sum(ok and not theirs[j] for j, ok in mine.items())
  only_baseline = sum(theirs[j] and not ok for j, ok in mine.items())
  split = only_policy + only_baseline
  return dict(only_policy=only_policy, only_baseline=only_baseline,
              paired_p=float(stats.binomtest(only_policy, split).pvalue) if split else 1.0)


def _robustness_markdown(table, magnitudes) -> str:
  settings = list(dict.fromkeys(t["setting"] for t in table))
  settings = [s for s in settings if s == "baseline"] + [s for s in settings if s != "baseline"]
  lines = ["| Force | Policy | " + " | ".join(settings) + " |", "|---|---|" + "---|" * len(settings)]
  cell = {(t["setting"], t["force"]): t for t in table}
  paired = any(t["only_policy"] is not None for t in table)
  for m in magnitudes:
    entries = [cell[(s, float(m))] for s in settings]
    nan = lambda x, fmt: "--" if not np.isfinite(x) else fmt.format(x)
    lines.append(f"| {m:g} N | Success Rate | " + " | ".join(f"{100 * e['success_rate']:.0f}%" for e in entries) + " |")
    lines.append("|  | 95% interval | " + " | ".join(
        f"{100 * e['success_low']:.0f}–{100 * e['success_high']:.0f}%" for e in entries) + " |")
    if paired:
      lines.append("|  | Only it / only baseline (p) | " + " | ".join(
          "--" if e["only_policy"] is None else f"{e['only_policy']} / {e['only_baseline']} ({e['paired_p']:.2g})"
          for e in entries) + " |")
    lines.append("|  | Peak Torque | " + " | ".join(nan(e["peak_torque"], "{:.3f}") for e in entries) + " |")
    lines.append("|  | Std | " + " | ".join(nan(e["std"], "±{:.3f}") for e in entries) + " |")
  return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------- compliance
def compliance(policy: Policy, baseline: Policy | None = None, *, preference=(0.0, 2.0, 2.0),
               forces=tuple(np.arange(0.0, 40.01, 2.0)), torques=tuple(np.arange(0.0, 10.01, 0.5)), threshold=0.3,
               yaw_threshold=0.3, duration_s=5.0, steady_s=3.0, seed=0) -> Report:
  """The simulated dynamometer: the smallest constant force (x, y) / torque (yaw) moving the robot at the threshold.

  Zero command. A magnitude moves the robot when the steady mean velocity along the push reaches the threshold
  without a fall; the smallest such magnitude of the sweep is reported (None when none does).
  """
  setups = ([(f"force x {f:g} N", (0.0, 0.0, 0.0), (f, 0.0), 0.0, 0) for f in forces]
            + [(f"force y {f:g} N", (0.0, 0.0, 0.0), (0.0, f), 0.0, 1) for f in forces]
            + [(f"torque {t:g} N m", (0.0, 0.0, 0.0), (0.0, 0.0), t, 2) for t in torques])
  axes = [("x", 0, forces, threshold), ("y", 1, forces, threshold), ("yaw", 2, torques, yaw_threshold)]
  rows, minimal, fronts = [], {}, {}
  for role, pol in _policies(policy, baseline).items():
    r = _run_constant(pol, role, setups, [preference], duration_s, steady_s, seed)
    for row, (_, _, _, _, comp), mag in zip(r, setups, list(forces) * 2 + list(torques)):
      row.update(axis=axes[comp][0], magnitude=float(mag), response=row[f"mean_{COMPONENTS[comp]}"])
    minimal[role] = {name: _smallest([x for x in r if x["axis"] == name], thr) for name, _, _, thr in axes}
    fronts[role] = []
    for name, _, _, _ in axes:
      trials = [x for x in r if x["axis"] == name]
      points = np.array([[-x["mse_command"], -x["mse_force"]] for x in trials if not x["fell"]])
      fronts[role].append(_front_metrics(name, points, np.array([x["target_gap_sq"] for x in trials])))
    rows += r
  summary = dict(
      protocol="compliance", settings=dict(preference=list(preference), forces=list(forces), torques=list(torques),
                                           threshold=threshold, yaw_threshold=yaw_threshold, duration_s=duration_s,
                                           steady_s=steady_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()}, smallest=minimal, pareto=fronts)
  return Report("compliance", {"compliance": rows}, summary, {"compliance": evaluation_plots.compliance(rows, axes)}, {})


def _smallest(trials, threshold):
  moving = [t["magnitude"] for t in trials if t["response"] >= threshold and not t["fell"]]
  return min(moving) if moving else None


# ---------------------------------------------------------------------------------------- release
RELEASE_DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}


def release(policy: Policy, baseline: Policy | None = None, *, weights=(0.0, 1.0, 2.0), forces=(10.0, 20.0),
            directions=tuple(RELEASE_DIRECTIONS), w_r=1.0, hold_s=3.0, after_s=3.0, threshold=0.15, within_s=1.5,
            seed=0) -> Report:
  """Coming to rest: zero command, a constant force held for `hold_s`, then released for `after_s`.

  Per trial the settle time is how long after the release the planar speed takes to fall below `threshold` for
  good (NaN if it is still above at the end, or the robot fell); the trial is at rest when that is <= `within_s`.
  The speed is that of the planar velocity averaged over the last gait period (1 / the default gait frequency),
  so the sway of a robot stepping in place is not counted as motion.
  """
  setups = [(f"{f:g} N {d}", f * np.asarray(RELEASE_DIRECTIONS[d])) for f in forces for d in directions]
  sweep = [(w, 2.0 - w, w_r) for w in weights]
  rows, traces = [], []
  for role, pol in _policies(policy, baseline).items():
    ev = evaluator(pol.config)
    trials = [(p, s) for p in ev.preferences(sweep) for s in setups]
    hold, steps = _steps(hold_s, ev.env.dt), _steps(hold_s + after_s, ev.env.dt)
    force = np.zeros((steps, len(trials), 2), np.float32)
    force[:hold] = np.array([s[1] for _, s in trials], np.float32)
    base = constant_schedule([p for p, _ in trials], np.zeros((len(trials), 3)), force[0], np.zeros(len(trials)),
                             steps)
    trace = ev.rollout(pol.params, base.replace(force=force), seed, pol.heading_hold)
    period = _steps(1.0 / ev.env.default_gait_frequency, ev.env.dt)
    speed = np.linalg.norm(trailing_mean(trace.velocity[..., :2], period), axis=-1)  # [T, B]
    settle = settle_time(speed[hold:], threshold, ev.env.dt)
    fell = trace.fall.max(axis=0) > 0
    settle[fell] = np.nan
    before = speed[max(0, hold - _steps(0.5, ev.env.dt)):hold].mean(axis=0)
    rows += [dict(policy=role, condition=s[0], w_c=float(p[0]), w_f=float(p[1]), w_r=float(p[2]),
                  speed_before_release=float(before[i]), settle_s=float(settle[i]),
                  at_rest=bool(settle[i] <= within_s), fell=bool(fell[i])) for i, (p, s) in enumerate(trials)]
    traces += [dict(policy=role, condition=s[0], w_c=float(p[0]), t=round((j + 1 - hold) * ev.env.dt, 4),
                    speed=float(speed[j, i])) for i, (p, s) in enumerate(trials) for j in range(steps)]
  summary = dict(
      protocol="release", settings=dict(weights=list(weights), forces=list(forces), directions=list(directions),
                                        w_r=w_r, hold_s=hold_s, after_s=after_s, threshold=threshold,
                                        within_s=within_s, seed=seed),
      names={role: p.name for role, p in _policies(policy, baseline).items()},
      at_rest={role: _release_counts([r for r in rows if r["policy"] == role]) for role in _policies(policy, baseline)})
  return Report("release", {"release": rows, "release_traces": traces}, summary,
                {"release": evaluation_plots.release(traces, threshold, within_s)}, {})


def trailing_mean(x: np.ndarray, steps: int) -> np.ndarray:
  """[T, ...] mean of `x` [T, ...] over the last `steps` steps up to each one (fewer at the start)."""
  total = np.concatenate([np.zeros_like(x[:1]), np.cumsum(x, axis=0)])
  end = np.arange(1, x.shape[0] + 1)
  start = np.maximum(0, end - steps)
  return (total[end] - total[start]) / (end - start).reshape((-1,) + (1,) * (x.ndim - 1))


def settle_time(speed: np.ndarray, threshold: float, dt: float) -> np.ndarray:
  """[B] seconds until `speed` [T, B] stays below `threshold` to the end (0 if always below; NaN if never)."""
  above = speed >= threshold
  last = np.where(above.any(axis=0), speed.shape[0] - 1 - np.argmax(above[::-1], axis=0), -1)
  return np.where(above[-1], np.nan, (last + 1) * dt).astype(np.float64)


def _release_counts(rows) -> dict:
  settled = [r["settle_s"] for r in rows if np.isfinite(r["settle_s"])]
  return dict(trials=len(rows), at_rest=sum(r["at_rest"] for r in rows), fell=sum(r["fell"] for r in rows),
              max_settle_s=max(settled) if settled else None)


# --------------------------------------------------------------------------------------- standing
def standing(policy: Policy, baseline: Policy | None = None, *, weights=(0.0, 1.0, 2.0), w_r=1.0, trials=4,
             duration_s=6.0, steady_s=3.0, min_feet_down=0.95, seed=0) -> Report:
  """Standing still: zero command and no force, `trials` episodes (reset noise differs) per preference.

  Over the last `steady_s` per trial: the share of steps with both feet on the ground, the drift (norm of the mean
  planar velocity) and the mean yaw rate. A trial stands when both feet are down at least `min_feet_down` of that
  time and the robot did not fall; stepping in place, however little it drifts, does not.
  """
  sweep = [(w, 2.0 - w, w_r) for w in weights]
  roles = _policies(policy, baseline)
  rows = []
  for role, pol in roles.items():
    ev = evaluator(pol.config)
    prefs = np.repeat(ev.preferences(sweep), trials, axis=0)
    steps = _steps(duration_s, ev.env.dt)
    batch = len(prefs)
    trace = ev.rollout(pol.params, constant_schedule(prefs, np.zeros((batch, 3)), np.zeros((batch, 2)),
                                                     np.zeros(batch), steps), seed, pol.heading_hold)
    window = _steady_window(steps, steady_s, ev.env.dt)
    feet_down = trace.feet_down[window].mean(axis=0)
    mean = trace.velocity[window].mean(axis=0)
    fell = trace.fall.max(axis=0) > 0
    rows += [dict(policy=role, w_c=float(p[0]), w_f=float(p[1]), w_r=float(p[2]), trial=i % trials,
                  feet_down=float(feet_down[i]), drift=float(np.linalg.norm(mean[i, :2])),
                  yaw_rate=float(abs(mean[i, 2])), stands=bool(feet_down[i] >= min_feet_down and not fell[i]),
                  fell=bool(fell[i])) for i, p in enumerate(prefs)]
  summary = dict(
      protocol="standing", settings=dict(weights=list(weights), w_r=w_r, trials=trials, duration_s=duration_s,
                                         steady_s=steady_s, min_feet_down=min_feet_down, seed=seed),
      names={role: p.name for role, p in roles.items()},
      standing={role: _standing_counts([r for r in rows if r["policy"] == role]) for role in roles})
  return Report("standing", {"standing": rows}, summary, {}, {"standing_table": _standing_markdown(rows, summary)})


def _standing_counts(rows) -> dict:
  return dict(trials=len(rows), stands=sum(r["stands"] for r in rows), fell=sum(r["fell"] for r in rows),
              feet_down=float(np.mean([r["feet_down"] for r in rows])),
              max_drift=float(max(r["drift"] for r in rows)))


def _standing_markdown(rows, summary) -> str:
  lines = ["| policy | w_c | trials standing | both feet down | drift m/s (max) | yaw rate rad/s (max) |",
           "|---|---|---|---|---|---|"]
  for role, name in summary["names"].items():
    for w_c in dict.fromkeys(r["w_c"] for r in rows if r["policy"] == role):
      group = [r for r in rows if r["policy"] == role and r["w_c"] == w_c]
      lines.append(f"| {name} | {w_c:g} | {sum(r['stands'] for r in group)} / {len(group)} "
                   f"| {100 * np.mean([r['feet_down'] for r in group]):.0f} % "
                   f"| {max(r['drift'] for r in group):.3f} | {max(r['yaw_rate'] for r in group):.3f} |")
  return "\n".join(lines) + "\n"


# -------------------------------------------------------------------------------------------- CLI
def run_protocol(name: str, policy: Policy, baseline: Policy | None = None, **kwargs) -> Report:
  """Runs protocol `name` with the keyword arguments it accepts (the others are ignored)."""
  if name not in PROTOCOLS:
    raise ValueError(f"Unknown protocol {name!r}; choose one of {PROTOCOLS}")
  fn = globals()[name]
  accepted = inspect.signature(fn).parameters
  return fn(policy, baseline, **{k: v for k, v in kwargs.items() if k in accepted and v is not None})


def force_magnitudes(text: str) -> tuple[float, ...]:
  """`--magnitudes=60,80`: positive force magnitudes in N, comma-separated."""
  try:
    values = tuple(float(v) for v in text.split(","))
  except ValueError:
    raise argparse.ArgumentTypeError(f"{text!r} is not comma-separated numbers, e.g. 30,40,50") from None
  if not all(v > 0 for v in values):
    raise argparse.ArgumentTypeError(f"force magnitudes must be positive, got {text!r}")
  return values


def positive_int(text: str) -> int:
  """`--trials=20`: a whole number >= 1."""
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"{text!r} is not a whole number, e.g. 20") from None
  if value < 1:
    raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
  return value


def main(argv=None) -> None:
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  source = parser.add_mutually_exclusive_group(required=True)
  source.add_argument("--workdir", help="training workdir (latest checkpoint)")
  source.add_argument("--policy", help="exported .npz policy")
  parser.add_argument("--protocol", required=True, choices=PROTOCOLS)
  parser.add_argument("--out", help="output folder (default: eval/<policy name>)")
  parser.add_argument("--baseline", help="baseline workdir or .npz, evaluated beside the policy")
  parser.add_argument("--trials", type=positive_int,
                      help="robustness: trials per force magnitude (default 20); standing: per preference (default 4)")
  parser.add_argument("--magnitudes", type=force_magnitudes,
                      help="robustness: force magnitudes in N, comma-separated (default 30,40,50, the paper's)")
  parser.add_argument("--duration_s", type=float, help="trial length (default: the protocol's)")
  parser.add_argument("--steady_s", type=float, help="steady window at the end of a trial / segment")
  parser.add_argument("--seed", type=int, default=0)
  parser.add_argument("--step_in_place", action="store_true",
                      help="run the gait clock at zero command too (policy and baseline), instead of standing")
  parser.add_argument("--heading_hold", type=float, default=0.0,
                      help="drive policy and baseline through a heading hold of this gain, (rad/s)/rad (0: off)")
  args = parser.parse_args(argv)
  # Orbax, imported here as in load_policy: a workdir's restore raises its CheckpointError.
  from mjx_morl import checkpoint  # pylint: disable=import-outside-toplevel
  with cli.reporting_bad_input(parser, checkpoint.CheckpointError):
    policy = load_policy(args.workdir or args.policy)
    baseline = load_policy(args.baseline, name=None) if args.baseline else None
    if args.step_in_place:
      policy, baseline = stepping_in_place(policy), baseline and stepping_in_place(baseline)
    if args.heading_hold:
      hold = lambda p: holding_heading(p, args.heading_hold)
      policy, baseline = hold(policy), baseline and hold(baseline)
    report = run_protocol(args.protocol, policy, baseline, trials=args.trials, magnitudes=args.magnitudes,
                          duration_s=args.duration_s, steady_s=args.steady_s, seed=args.seed)
  out = args.out or f"eval/{policy.name}"
  for path in write_report(report, out):
    print(path)


if __name__ == "__main__":
  main()
