"""External forces, pushes, terrain and domain randomization as pure functions over their own state.

The curriculum level c in [0, 1] (training progress, driven by the trainer) sets the force range
(wide -> narrow, as in the paper; optionally scaled up from 0 over the first `force_warmup` of c), the push
strength (0 -> max) and the terrain (flat -> rough).
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct


def interpolate(bounds, level: jax.Array) -> jax.Array:
  """bounds[0] at level 0, bounds[1] at level 1, linear in between."""
  return bounds[0] + (bounds[1] - bounds[0]) * jnp.clip(level, 0.0, 1.0)


@struct.dataclass
class Wrench:
  """A force process sample, held on the trunk for `timer` policy steps (world frame, or the trunk's heading frame
  with perturb.force_follows_heading)."""
  force: jax.Array  # [3] N, z = 0
  torque: jax.Array  # [3] N m, only z non-zero
  timer: jax.Array  # () int32 policy steps left


def sample_wrench(rng: jax.Array, cfg, level: jax.Array, ctrl_dt: float) -> Wrench:
  """Draws a horizontal force and a yaw torque for the next interval (or none)."""
  keys = dict(zip(("force", "torque", "none", "no_torque", "timer"), jax.random.split(rng, 5)))
  # An optional warm-up first scales the bounds up from 0, so the policy can learn to balance unpushed.
  warmup = jnp.clip(level / cfg.force_warmup, 0.0, 1.0) if cfg.force_warmup > 0 else 1.0
  force_bound = warmup * interpolate(cfg.force_range, level / cfg.force_curriculum_end)
  torque_bound = warmup * interpolate(cfg.torque_range, level / cfg.force_curriculum_end)
  force_xy = jax.random.uniform(keys["force"], (2,), minval=-1.0, maxval=1.0) * force_bound
  torque_z = jax.random.uniform(keys["torque"], (), minval=-1.0, maxval=1.0) * torque_bound
  active = jax.random.uniform(keys["none"]) >= cfg.no_force_probability
  torque_on = jax.random.uniform(keys["no_torque"]) >= cfg.no_torque_probability
  lo, hi = (round(s / ctrl_dt) for s in cfg.force_interval_s)
  return Wrench(
      force=jnp.concatenate([force_xy, jnp.zeros(1)]) * active,
      torque=jnp.zeros(3).at[2].set(torque_z * active * torque_on),
      timer=jax.random.randint(keys["timer"], (), lo, hi + 1),
  )


def world_force(force: jax.Array, yaw: jax.Array, follows_heading: bool) -> jax.Array:
  """[3] the held force in the world frame: as drawn, or drawn in the heading frame of a trunk at `yaw` (rad)."""
  if not follows_heading:
    return force
  c, s = jnp.cos(yaw), jnp.sin(yaw)
  return jnp.array([c * force[0] - s * force[1], s * force[0] + c * force[1], force[2]])


def step_wrench(rng: jax.Array, wrench: Wrench, cfg, level: jax.Array, ctrl_dt: float) -> Wrench:
  """Counts the interval down and resamples when it ends."""
  fresh = sample_wrench(rng, cfg, level, ctrl_dt)
  expired = wrench.timer <= 1
  held = wrench.replace(timer=wrench.timer - 1)
  return jax.tree.map(lambda a, b: jnp.where(expired, a, b), fresh, held)


def push_steps(rng: jax.Array, cfg, ctrl_dt: float) -> jax.Array:
  lo, hi = (round(s / ctrl_dt) for s in cfg.push_interval_s)
  return jax.random.randint(rng, (), lo, hi + 1)


def push_velocity(rng: jax.Array, cfg, level: jax.Array, still: jax.Array) -> jax.Array:
  """A sudden planar velocity impulse [3] (m/s) of random direction, magnitude up to the curriculum bound.

  `still` (() bool, the command is zero) scales the bound by `cfg.still_push_scale`.
  """
  key_dir, key_mag = jax.random.split(rng)
  angle = jax.random.uniform(key_dir, (), maxval=2 * jnp.pi)
  bound = interpolate(cfg.push_velocity, level) * jnp.where(still, cfg.still_push_scale, 1.0)
  magnitude = jax.random.uniform(key_mag, ()) * bound
  return magnitude * jnp.array([jnp.cos(angle), jnp.sin(angle), 0.0])


def is_rough(level: jax.Array, switch: float) -> jax.Array:
  return level >= switch


@struct.dataclass
class DomainParams:
  """Per-episode physical parameters (drawn at reset, applied in every step)."""
  friction: jax.Array  # () floor sliding friction
  trunk_com_offset: jax.Array  # [3] m
  trunk_mass_scale: jax.Array  # ()
  link_mass_scale: jax.Array  # [nbody]
  kp: jax.Array  # [12]
  kd: jax.Array  # [12]
  joint_friction: jax.Array  # [12] N m
  action_delay: jax.Array  # () int32 substeps before a new target takes effect


class Nominal(NamedTuple):
  kp: jax.Array
  kd: jax.Array
  nbody: int


def sample_domain(rng: jax.Array, cfg, nominal: Nominal) -> DomainParams:
  k = dict(zip(("mu", "com", "mass", "links", "kp", "kd", "fric", "delay"), jax.random.split(rng, 8)))
  u = lambda key, bounds, shape=(): jax.random.uniform(key, shape, minval=bounds[0], maxval=bounds[1])
  n = nominal.kp.shape[0]
  return DomainParams(
      friction=u(k["mu"], cfg.friction),
      trunk_com_offset=u(k["com"], (-cfg.trunk_com_offset, cfg.trunk_com_offset), (3,)),
      trunk_mass_scale=u(k["mass"], cfg.trunk_mass_scale),
      link_mass_scale=u(k["links"], cfg.link_mass_scale, (nominal.nbody,)),
      kp=nominal.kp * u(k["kp"], cfg.gain_scale, (n,)),
      kd=nominal.kd * u(k["kd"], cfg.gain_scale, (n,)),
      joint_friction=u(k["fric"], cfg.joint_friction, (n,)),
      action_delay=jax.random.randint(k["delay"], (), cfg.action_delay_substeps[0],
                                      cfg.action_delay_substeps[1] + 1),
  )


def nominal_domain(nominal: Nominal) -> DomainParams:
  """The model as written: no randomization (evaluation, tests)."""
  n = nominal.kp.shape[0]
  return DomainParams(
      friction=jnp.ones(()), trunk_com_offset=jnp.zeros(3), trunk_mass_scale=jnp.ones(()),
      link_mass_scale=jnp.ones(nominal.nbody), kp=nominal.kp, kd=nominal.kd, joint_friction=jnp.zeros(n),
      action_delay=jnp.zeros((), jnp.int32))
