"""Reward terms and their grouping into the three objectives [r_c, r_f, r_r].

Every term is a small pure function returning an unscaled scalar (shape ()). The two task objectives are
Gaussian kernels on velocity errors; the regularization objective is the scaled sum of the named terms of
`reward.scales` (Booster Gym's set and scales). The vector is a rate per second; the scalar PPO reward of a
policy step is formed in one place, `scalarize`: ctrl_dt * w . r, as Booster Gym multiplies its scales by dt;
`ppo_reward` optionally clips it at 0, as Booster Gym does.
"""
from typing import Callable, Mapping

import jax
import jax.numpy as jnp

from mjx_morl import perturbations

OBJECTIVES = ("command", "force", "regularization")


def velocity_kernel(velocity: jax.Array, target: jax.Array, sigma: float, yaw_weight: float,
                    yaw_sigma: float) -> jax.Array:
  """Tracking kernel in [0, 1]; 1 exactly when velocity == target.

  Args:
    velocity: [3] (v_x, v_y, w_z) in the heading frame (m/s, rad/s).
    target: [3] the same quantities to match.
    sigma: planar kernel width (m²/s²).
    yaw_weight: weight of the yaw kernel relative to the planar one.
    yaw_sigma: yaw kernel width (rad²/s²).
  """
  planar = jnp.exp(-jnp.sum(jnp.square(velocity[:2] - target[:2])) / sigma)
  yaw = jnp.exp(-jnp.square(velocity[2] - target[2]) / yaw_sigma)
  return (planar + yaw_weight * yaw) / (1.0 + yaw_weight)


def force_equivalent_velocity(force: jax.Array, torque_z: jax.Array, k: float, k_tau: float) -> jax.Array:
  """The velocity-resistance model: v_ext = k F_xy, w_ext = k_tau tau_z. Returns [3]."""
  return jnp.concatenate([k * force[:2], (k_tau * torque_z)[None]])


def stand_cue(command: jax.Array, v_ext: jax.Array, stand_below: float) -> jax.Array:
  """1.0 where the robot is to stand: zero command [3] and |v_ext| [3] below `stand_below`; else 0.0."""
  return (jnp.all(command == 0) & (jnp.linalg.norm(v_ext) < stand_below)).astype(jnp.float32)


def scalarize(reward: jax.Array, preference: jax.Array, dt: float) -> jax.Array:
  """dt * w . r over the last axis: [..., K] x [..., K] -> [...]."""
  return dt * jnp.sum(reward * preference, axis=-1)


def ppo_reward(reward: jax.Array, preference: jax.Array, dt: float, clip) -> jax.Array:
  """The scalar PPO reward: `scalarize`, clipped at 0 where `clip` (a bool, or a boolean mask of the total's
  shape) holds, as Booster Gym's `only_positive_rewards`. Unclipped, a falling robot's penalties (r_r of about
  -6.6 /s) outweigh its task rewards, so ending an episode early would pay."""
  total = scalarize(reward, preference, dt)
  return jnp.where(clip, jnp.maximum(total, 0.0), total)


# Regularization terms. `s` is a mapping of per-step quantities built by the env (see envs/t1.py `_reward_inputs`).
def survival(s):
  """+1 per step alive."""
  return jnp.ones(())


def base_height(s):
  """(h - h_target)^2, h above the terrain [m^2]; penalty."""
  return jnp.square(s["height"] - s["height_target"])


def orientation(s):
  """|g_xy|^2 of the projected gravity; penalty for tilting."""
  return jnp.sum(jnp.square(s["gravity"][:2]))


def torques(s):
  """sum tau^2 [N^2 m^2], mean over the substeps; penalty."""
  return jnp.sum(jnp.square(s["torque"]))


def torque_tiredness(s):
  """sum min((tau / tau_lim)^2, 1); penalty near the motor limits."""
  return jnp.sum(jnp.minimum(jnp.square(s["torque"] / s["torque_limit"]), 1.0))


def power(s):
  """sum max(tau qdot, 0) [W]; penalty on positive mechanical power."""
  return jnp.sum(jnp.maximum(s["torque"] * s["joint_vel"], 0.0))


def lin_vel_z(s):
  """v_z^2 of the trunk [m^2/s^2]; penalty."""
  return jnp.square(s["base_lin_vel"][2])


def ang_vel_xy(s):
  """roll and pitch rate squared [rad^2/s^2]; penalty."""
  return jnp.sum(jnp.square(s["base_ang_vel"][:2]))


def dof_vel(s):
  """sum qdot^2; penalty."""
  return jnp.sum(jnp.square(s["joint_vel"]))


def dof_acc(s):
  """sum ((qdot_prev - qdot) / dt)^2; penalty."""
  return jnp.sum(jnp.square((s["last_joint_vel"] - s["joint_vel"]) / s["dt"]))


def root_acc(s):
  """sum over the 6-D root velocity of ((v_prev - v) / dt)^2; penalty."""
  return jnp.sum(jnp.square((s["last_root_vel"] - s["root_vel"]) / s["dt"]))


def action_rate(s):
  """sum of squared joint-target changes between policy steps [rad^2]; penalty."""
  return jnp.sum(jnp.square(s["target_delta"]))


def dof_pos_limits(s):
  """number of joints outside their range; penalty."""
  q, lo, hi = s["joint_pos"], s["joint_range"][:, 0], s["joint_range"][:, 1]
  return jnp.sum((q < lo) | (q > hi)).astype(jnp.float32)


def feet_slip(s):
  """sum over feet in contact of |v_foot|^2 [m^2/s^2]; penalty."""
  return jnp.sum(jnp.sum(jnp.square(s["feet_vel"][:, :2]), axis=-1) * s["feet_contact"])


def feet_yaw_diff(s):
  """wrapped (yaw_right - yaw_left)^2 [rad^2]; penalty."""
  return jnp.square(_wrap(s["feet_yaw"][1] - s["feet_yaw"][0]))


def feet_yaw_mean(s):
  """wrapped (yaw_base - mean feet yaw)^2 [rad^2]; penalty."""
  mean = s["feet_yaw"][0] + 0.5 * _wrap(s["feet_yaw"][1] - s["feet_yaw"][0])
  return jnp.square(_wrap(s["base_yaw"] - mean))


def feet_roll(s):
  """sum of feet roll^2 [rad^2]; penalty."""
  return jnp.sum(jnp.square(s["feet_roll"]))


def feet_distance(s):
  """clip(d_ref - lateral feet distance in the heading frame, 0, 0.1) [m]; penalty for crossing feet."""
  return jnp.clip(s["feet_distance_ref"] - s["feet_lateral_distance"], 0.0, 0.1)


def feet_swing(s):
  """1 per foot in the air during its swing window of the gait phase; reward (0 with the clock stopped or while
  the robot is to stand, see `feet_stance`)."""
  phase, window = s["gait_phase"], s["swing_window"]
  left = (jnp.abs(phase - 0.25) < window / 2) & (s["feet_contact"][0] < 0.5)
  right = (jnp.abs(phase - 0.75) < window / 2) & (s["feet_contact"][1] < 0.5)
  return (left.astype(jnp.float32) + right.astype(jnp.float32)) * (s["gait_frequency"] > 0) * (1.0 - s["stand"])


def feet_stance(s):
  """`stance_weight` while both feet touch the ground and the robot is to stand (`stand`: zero command, little or
  no force; the gait clock may run, so the policy must tell standing from stepping by what it senses); reward."""
  return jnp.all(s["feet_contact"] > 0.5).astype(jnp.float32) * s["stand"] * s["stance_weight"]


def _wrap(angle: jax.Array) -> jax.Array:
  return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


TERMS: Mapping[str, Callable] = {
    f.__name__: f
    for f in (survival, base_height, orientation, torques, torque_tiredness, power, lin_vel_z, ang_vel_xy,
              dof_vel, dof_acc, root_acc, action_rate, dof_pos_limits, feet_slip, feet_yaw_diff, feet_yaw_mean,
              feet_roll, feet_distance, feet_swing, feet_stance)
}


def active_scales(scales: Mapping[str, float]) -> dict:
  """The non-zero scales, checked against the known terms (scale-0 terms are never computed)."""
  unknown = sorted(set(scales) - set(TERMS))
  if unknown:
    raise ValueError(f"Unknown reward terms {unknown} in reward.scales; known terms: {sorted(TERMS)}")
  return {k: float(v) for k, v in scales.items() if v != 0.0}


def regularization(s, scales: Mapping[str, float], penalty_scale: jax.Array | float = 1.0) -> tuple[jax.Array, dict]:
  """r_r = sum_k scale_k term_k(s), the penalties (negative scales) times `penalty_scale`; also returns every
  scaled term for logging."""
  scaled = {name: scale * (penalty_scale if scale < 0 else 1.0) * TERMS[name](s) for name, scale in scales.items()}
  return sum(scaled.values()), scaled


def penalty_scale(curriculum: jax.Array, start: float, end_level: float) -> jax.Array:
  """`start` at curriculum 0, growing linearly to 1 at `end_level` (1 from the start if end_level is 0)."""
  if end_level <= 0:
    return jnp.ones_like(curriculum)
  return perturbations.interpolate((start, 1.0), curriculum / end_level)
