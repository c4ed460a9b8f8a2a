"""A new run seeded with an exported policy (`run.init_policy`), e.g. to fine-tune it under changed rewards.

The export holds the deployed part and, in its metadata, the exploration noise its run ended with: a run
seeded with it explores as the export's run ended, instead of from `network.init_noise_std` (0.5: the seeded
policy's objectives fall to those of an untrained stage, docs/RESULTS.md, forty-ninth session). Exports
written before they held it leave the noise fresh. The critic, decoder and optimizer start fresh;
`ppo.critic_warmup_steps` holds the actor still while the critic first fits it (mjx_morl/ppo.py).

The normalizer needs care. Brax keeps one sample count for all observation keys, and the export has no
privileged statistics. With a small count, the first updates would replace the exported statistics and shift
the inputs the actor was trained on. So the privileged statistics are estimated from a rollout of the seeded
policy at the final curriculum level. Every statistic then counts as `num_timesteps` samples: the run's own
data moves them as slowly as it would late in a run that long.
"""
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from brax.training import types as brax_types

from mjx_morl import export, inference, networks, ppo
from mjx_morl.envs import t1

STATISTICS_STEPS = 100  # policy steps (2 s) of the rollout that estimates the privileged statistics


class Init(NamedTuple):
  """What a warm start takes from an export."""
  arrays: dict  # the export's weights and normalizer statistics (inference.load_arrays)
  exploration_std: np.ndarray | None  # [action size]; None: the export holds none


def load(cfg) -> Init:
  """What the export at `cfg.run.init_policy` seeds, checked against `cfg` before anything compiles.

  Raises:
    FileNotFoundError, ValueError: no export there, a broken one, or one whose networks `cfg` does not build.
  """
  path = cfg.run.init_policy
  arrays, meta = inference.load_arrays(path)
  n, obs_size = cfg.network, t1.observation_sizes(cfg.env.history_length)
  built = {"encoder": [obs_size["history"], *n.encoder_hidden, n.latent_size],
           "actor": [obs_size["actor"] + n.latent_size, *n.actor_hidden, len(cfg.env.joint_names)]}
  differ = [f"{key}: export {a!r} vs config {b!r}" for key, a, b in (
      ("network.activation", meta["activation"], n.activation),
      ("env.joint_names", meta["joint_names"], list(cfg.env.joint_names)),
      ("env.history_length", meta["history_length"], cfg.env.history_length),
      *((f"{name} layer sizes", meta["layer_sizes"][name], built[name]) for name in inference.NETWORKS),
  ) if a != b]
  if differ:
    raise ValueError(f"run.init_policy={path} does not fit this config: {'; '.join(differ)}. Set these "
                     f"to the export's values (its metadata holds its whole training config).")
  std = meta.get("exploration_std")
  if std is not None:
    std = np.asarray(std, np.float32)
    if std.shape != (len(cfg.env.joint_names),) or not np.all(np.isfinite(std) & (std > 0)):
      raise ValueError(f"run.init_policy={path}: metadata exploration_std must be {len(cfg.env.joint_names)} "
                       f"positive numbers, got {meta['exploration_std']!r}; re-export the policy")
  return Init(arrays, std)


def seed(cfg, rollout: Callable, sharding: ppo.TrainState, state: ppo.TrainState, init: Init) -> ppo.TrainState:
  """`state` (a fresh run's) with the exported encoder, actor, normalizer and noise, placed like `sharding`.

  `rollout` is `statistics_rollout(cfg, env, nets)`.
  """
  params = export.with_exported(state.params, init.arrays).replace(log_std=initial_log_std(init, state.params.log_std))
  # Placed as `statistics_rollout_args` describes them, so that a rollout compiled ahead for those is the one used.
  params = jax.device_put(params, sharding.params)
  privileged = np.asarray(rollout(params, jax.device_put(jax.random.fold_in(state.rng, 1), sharding.rng)))
  mean = {**params.normalizer.mean, "privileged": jnp.asarray(privileged.mean(axis=0), jnp.float32)}
  std = {**params.normalizer.std,
         "privileged": jnp.asarray(np.maximum(privileged.std(axis=0), ppo.NORMALIZER_STD_MIN), jnp.float32)}
  count = int(cfg.num_timesteps)
  normalizer = params.normalizer.replace(
      mean=mean, std=std, summed_variance={k: jnp.square(s) * count for k, s in std.items()},
      count=brax_types.UInt64(hi=jnp.asarray(count >> 32, jnp.uint32), lo=jnp.asarray(count & 0xFFFFFFFF, jnp.uint32)))
  # The fresh critic's advantages and the fresh decoder's reconstruction gradients (which reach the encoder) are
  # noise at first; a policy learning rate at the KL schedule's floor keeps them from moving the seeded actor
  # before the schedule has measured the KL they cause.
  lr = jnp.asarray(ppo.LR_BOUNDS[0] if cfg.ppo.lr_schedule == "adaptive_kl" else cfg.ppo.learning_rate, jnp.float32)
  return jax.device_put(state.replace(params=params.replace(normalizer=normalizer), learning_rate=lr), sharding)


def initial_log_std(init: Init, fresh: jax.Array) -> jax.Array:
  """The export's exploration noise as log std, or `fresh` (a new run's) where the export holds none."""
  return fresh if init.exploration_std is None else jnp.log(jnp.asarray(init.exploration_std, fresh.dtype))


def statistics_rollout(cfg, env: t1.T1Env, nets: networks.Networks) -> Callable:
  """Jitted (params, key) -> [steps * num_envs, 14] privileged observations of `params`' policy, from fresh
  episodes at level 1."""
  @jax.jit
  def rollout(params, key):
    k_reset, k_unroll = jax.random.split(key)
    env_state = jax.vmap(env.reset)(jax.random.split(k_reset, cfg.num_envs), jnp.ones(cfg.num_envs))
    _, data = ppo.unroll(env, nets, params, env_state, k_unroll, STATISTICS_STEPS)
    return data.obs["privileged"].reshape(-1, t1.PRIVILEGED_SIZE)
  return rollout


def statistics_rollout_args(template: ppo.TrainState, sharding: ppo.TrainState) -> tuple:
  """The abstract (params, key) that `seed` passes to the rollout, for compiling it ahead."""
  return ppo.placed_shapes(template.params, sharding.params), ppo.placed_shapes(template.rng, sharding.rng)
