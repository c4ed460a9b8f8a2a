"""A new run seeded with an exported policy (`run.init_policy`), e.g. to fine-tune it under changed rewards.

The export holds the deployed part only: encoder, actor and the actor / history normalizer. The critic,
decoder, exploration noise and optimizer start fresh. The normalizer needs care. Brax keeps one sample count
for all observation keys, and the export has no privileged statistics. With a small count, the first updates
would replace the exported statistics and shift the inputs the actor was trained on. So the privileged
statistics are estimated from a rollout of the seeded policy at the final curriculum level. Every statistic
then counts as `num_timesteps` samples: the run's own data moves them as slowly as it would late in a run
that long.
"""
import jax
import jax.numpy as jnp
import numpy as np
from brax.training import types as brax_types

from mjx_morl import export, inference, networks, ppo
from mjx_morl.envs import t1

STATISTICS_STEPS = 100  # policy steps (2 s) of the rollout that estimates the privileged statistics


def load(cfg) -> dict:
  """The arrays of the export at `cfg.run.init_policy`, checked against `cfg` before anything compiles.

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
  return arrays


def seed(cfg, env: t1.T1Env, nets: networks.Networks, sharding: ppo.TrainState, state: ppo.TrainState,
         arrays: dict) -> ppo.TrainState:
  """`state` (a fresh run's) with the exported encoder, actor and normalizer, placed like `sharding`."""
  params = export.with_exported(state.params, arrays)
  privileged = np.asarray(_privileged_rollout(cfg, env, nets, params, jax.random.fold_in(state.rng, 1)))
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


def _privileged_rollout(cfg, env, nets, params, key) -> jax.Array:
  """[steps * num_envs, 14] privileged observations of `params`' policy, from fresh episodes at level 1."""
  @jax.jit
  def rollout(params, key):
    k_reset, k_unroll = jax.random.split(key)
    env_state = jax.vmap(env.reset)(jax.random.split(k_reset, cfg.num_envs), jnp.ones(cfg.num_envs))
    _, data = ppo.unroll(env, nets, params, env_state, k_unroll, STATISTICS_STEPS)
    return data.obs["privileged"].reshape(-1, t1.PRIVILEGED_SIZE)
  return rollout(params, key)
