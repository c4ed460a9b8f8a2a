"""Preference-conditioned PPO with privileged reconstruction (paper Sec. III-C) as one compiled train step.

`train_step(TrainState) -> (TrainState, metrics)` runs, for every env at once:
  rollout (lax.scan of `unroll_length` vmapped env steps) -> GAE (once per rollout) ->
  epochs x minibatches of SGD (nested lax.scan) -> normalizer update -> curriculum update.

Choices made on purpose:
- GAE runs once per rollout with the values of the rollout's parameters (as RSL-RL / Booster Gym do), not in
  every minibatch as Brax does: the targets then stay fixed during the epochs, and the truncation bootstrap
  V(s_T) uses the pre-reset next observation, which a `[B, T]` recomputation would have to store anyway.
- The normalizer is updated after the SGD epochs, so the losses see the inputs exactly as the behaviour
  policy saw them (the probability ratio is 1 at the first minibatch); the next rollout uses the new stats.
- One stage: the encoder gets gradients from the actor's PPO loss and from the reconstruction loss.
- Scalar critic by default: V(o, o^p) of the scalarized reward dt * w . r. The preference is part of o, so a
  single head can represent the preference-conditioned value, and it is what the paper's PPO trains. The
  vector critic (`network.vector_critic`) predicts one value per objective and forms the advantage w . A;
  it is offered for comparison (it makes the critic's targets independent of w, at the cost of K heads).
"""
import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training import types as brax_types
from brax.training.acme import running_statistics
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_morl import networks, rewards
from mjx_morl.envs import t1

FORCE = t1.PRIVILEGED_SLICES["force"]
LR_BOUNDS = (1e-5, 1e-2)  # adaptive-KL learning rate stays inside these
LR_FACTOR = 1.5
# Floor of the normalizer's std. Brax's 1e-6 turns an input that has been constant so far (the force of a
# run whose force warm-up starts at 0 N) into values of ~1e6 as soon as it moves, and the critic and the
# reconstruction loss blow up (3e9 at the second update). Every informative input varies far more than this.
NORMALIZER_STD_MIN = 1e-2


@struct.dataclass
class TrainState:
  """The whole training state, one pytree: what a checkpoint holds and `train_step` carries."""
  params: networks.PolicyParams  # replicated over devices
  opt_state: optax.OptState  # of the trainable part of params (everything but the normalizer)
  env_state: t1.EnvState  # [num_envs, ...], sharded over the 'data' mesh axis
  rng: jax.Array
  env_steps: brax_types.UInt64  # env steps so far (64 bit: a long run passes 2^31)
  iteration: jax.Array  # () int32 train steps done
  learning_rate: jax.Array  # () float32, the policy's, adapted by the KL schedule
  curriculum: jax.Array  # () level of the last rollout, env_steps / num_timesteps clipped to [0, 1]


class Transition(NamedTuple):
  """One rollout, leaves [T, B, ...]."""
  obs: dict  # the observation the action was taken at
  action: jax.Array  # [T, B, A] Gaussian sample (the env clips it)
  log_prob: jax.Array  # [T, B] under the behaviour policy
  value: jax.Array  # [T, B, K] V(obs)
  next_value: jax.Array  # [T, B, K] V of the next observation *before* auto_reset (truncation bootstrap)
  reward: jax.Array  # [T, B, 3] objective rates (r_c, r_f, r_r) of the env
  preference: jax.Array  # [T, B, 3]
  done: jax.Array  # [T, B] episode ended at this step (termination or truncation)
  truncation: jax.Array  # [T, B] ended by time limit / leaving the terrain
  metrics: dict  # [T, B] env metrics


class Samples(NamedTuple):
  """Flattened rollout for SGD, leaves [N, ...]."""
  obs: dict
  action: jax.Array  # [N, A]
  log_prob: jax.Array  # [N]
  advantage: jax.Array  # [N] w . A for the vector critic
  target_value: jax.Array  # [N, K] GAE returns


def compute_gae(reward, value, next_value, done, truncation, discounting: float, gae_lambda: float):
  """Generalized advantage estimation over a rollout.

  Args:
    reward, value, next_value: [T, B] or [T, B, K]; `next_value[t]` is V of the observation reached by step t,
      taken before any reset.
    done, truncation: [T, B]. A truncated step bootstraps with `next_value`; a terminated one (done and not
      truncated) does not. Either way the recursion stops at the episode's end.
  Returns:
    (advantages, returns), shaped like `reward`.
  """
  expand = lambda x: x.reshape(x.shape + (1,) * (reward.ndim - done.ndim))
  termination = expand(done * (1.0 - truncation))
  carry_on = expand(1.0 - done)
  delta = reward + discounting * (1.0 - termination) * next_value - value

  def backward(acc, xs):
    delta_t, carry_on_t = xs
    acc = delta_t + discounting * gae_lambda * carry_on_t * acc
    return acc, acc

  _, advantage = jax.lax.scan(backward, jnp.zeros_like(delta[0]), (delta, carry_on), reverse=True)
  return advantage, advantage + value


def log_prob(action, mean, log_std):
  """[...] log density of a diagonal Gaussian."""
  z = (action - mean) * jnp.exp(-log_std)
  return jnp.sum(-0.5 * jnp.square(z) - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def ppo_loss(params: networks.PolicyParams, nets: networks.Networks, samples: Samples, *, clipping_epsilon,
             entropy_cost, value_loss_coef, reconstruction_coef, force_reconstruction_coef):
  """PPO clipped surrogate + value loss - entropy bonus + reconstruction loss of one minibatch.

  The reconstruction target is the *normalized* privileged observation; its force slice is weighted again
  by `force_reconstruction_coef` (L_rec,force of the paper). Returns (loss, metrics).
  """
  norm = networks.normalize(params, samples.obs)
  latent = networks.encode(nets, params, norm)
  mean = networks.action_mean(nets, params, norm, latent)
  log_ratio = log_prob(samples.action, mean, params.log_std) - samples.log_prob
  ratio = jnp.exp(log_ratio)
  advantage = (samples.advantage - samples.advantage.mean()) / (samples.advantage.std() + 1e-8)
  clipped = jnp.clip(ratio, 1.0 - clipping_epsilon, 1.0 + clipping_epsilon)
  policy_loss = -jnp.mean(jnp.minimum(ratio * advantage, clipped * advantage))
  value_loss = jnp.mean(jnp.square(samples.target_value - networks.value(nets, params, norm)))
  entropy = jnp.sum(params.log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))
  error = jnp.square(networks.reconstruct(nets, params, latent) - norm["privileged"])
  reconstruction = jnp.mean(jnp.sum(error, axis=-1))
  force_reconstruction = jnp.mean(jnp.sum(error[..., FORCE], axis=-1))
  loss = (policy_loss + value_loss_coef * value_loss - entropy_cost * entropy
          + reconstruction_coef * (reconstruction + force_reconstruction_coef * force_reconstruction))
  return loss, {
      "loss/total": loss, "loss/policy": policy_loss, "loss/value": value_loss, "loss/entropy": entropy,
      "loss/reconstruction": reconstruction, "loss/force_reconstruction": force_reconstruction,
      "train/approx_kl": jnp.mean((ratio - 1.0) - log_ratio),  # Schulman's unbiased estimator
      "train/clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > clipping_epsilon).astype(jnp.float32)),
  }


def adaptive_kl_learning_rate(lr, kl, desired_kl: float):
  """RSL-RL's rule: /1.5 when KL > 2 desired, x1.5 when KL < desired / 2, inside LR_BOUNDS."""
  lr = jnp.where(kl > 2.0 * desired_kl, lr / LR_FACTOR, jnp.where(kl < 0.5 * desired_kl, lr * LR_FACTOR, lr))
  return jnp.clip(lr, *LR_BOUNDS)


# The KL schedule bounds how far the *policy* moves per update; it says nothing about the critic and the decoder,
# which would otherwise be dragged to the schedule's floor with it (explained variance < 0 for hundreds of
# updates, see docs/RESULTS.md), so those two learn at the fixed `ppo.value_learning_rate`.
PARAM_GROUPS = dict(encoder="policy", actor="policy", log_std="policy", decoder="value", critic="value")


def make_optimizer(ppo_cfg) -> optax.GradientTransformation:
  # inject_hyperparams keeps the policy's learning rate in the optimizer state, so the KL schedule can set it.
  return optax.chain(optax.clip_by_global_norm(ppo_cfg.max_grad_norm), optax.partition(
      {"policy": optax.inject_hyperparams(optax.adam)(learning_rate=ppo_cfg.learning_rate),
       "value": optax.adam(ppo_cfg.value_learning_rate)}, _param_groups))


def _param_groups(trainable: networks.PolicyParams) -> networks.PolicyParams:
  return trainable.replace(**{name: jax.tree.map(lambda _, g=group: g, getattr(trainable, name))
                              for name, group in PARAM_GROUPS.items()})


def _with_learning_rate(opt_state, lr):
  clip_state, groups = opt_state
  policy = groups.inner_states["policy"]
  adam = policy.inner_state._replace(hyperparams={**policy.inner_state.hyperparams, "learning_rate": lr})
  return clip_state, groups._replace(inner_states={**groups.inner_states, "policy": policy._replace(inner_state=adam)})


def _trainable(params: networks.PolicyParams) -> networks.PolicyParams:
  """The parameters the optimizer owns: the normalizer is updated from data, never by gradients."""
  return params.replace(normalizer=None)


def make_mesh() -> Mesh:
  """A 1-D mesh 'data' over all visible devices (1 CPU, 1 GPU or several)."""
  return Mesh(np.asarray(jax.devices()), ("data",))


def state_sharding(state: TrainState, mesh: Mesh) -> TrainState:
  """Env states split over 'data' along the env axis; everything else replicated."""
  replicated, batched = NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec("data"))
  sharding = jax.tree.map(lambda _: replicated, state)
  return sharding.replace(env_state=jax.tree.map(lambda _: batched, state.env_state))


def placed_shapes(template, sharding):
  """Abstract arrays of `template`'s shapes placed as `sharding`, to compile a call ahead: jit's cache misses an
  abstract argument without its sharding."""
  return jax.tree.map(lambda t, s: jax.ShapeDtypeStruct(t.shape, t.dtype, sharding=s, weak_type=t.weak_type),
                      template, sharding)


def make_sgd(ppo_cfg, nets: networks.Networks, optimizer: optax.GradientTransformation) -> Callable:
  """Returns sgd(trainable, opt_state, lr, normalizer, samples, key, warming_up) -> (trainable, opt_state, lr,
  metrics): `ppo_cfg.num_updates_per_batch` epochs over `num_minibatches` shuffled minibatches of `samples`
  ([N, ...]), metrics averaged. `lr` is the policy's learning rate, adapted per minibatch by the KL schedule.
  While `warming_up` (a bool array) only the critic and decoder learn.
  """
  p = ppo_cfg
  loss = lambda trainable, normalizer, samples: ppo_loss(
      trainable.replace(normalizer=normalizer), nets, samples, clipping_epsilon=p.clipping_epsilon,
      entropy_cost=p.entropy_cost, value_loss_coef=p.value_loss_coef, reconstruction_coef=p.reconstruction_coef,
      force_reconstruction_coef=p.force_reconstruction_coef)
  grad_fn = jax.value_and_grad(loss, has_aux=True)
  next_lr = ((lambda lr, kl: adaptive_kl_learning_rate(lr, kl, p.desired_kl)) if p.lr_schedule == "adaptive_kl"
             else (lambda lr, kl: lr))

  def sgd(trainable, opt_state, lr, normalizer, samples: Samples, key, warming_up):
    size = samples.action.shape[0]

    def minibatch_step(carry, minibatch: Samples):
      trainable, opt_state, lr = carry
      (_, metrics), grads = grad_fn(trainable, normalizer, minibatch)
      # While the critic warms up the policy's learning rate is 0 (Adam's step is then exactly 0) and the KL
      # schedule holds still: an unmoved policy's KL of 0 would otherwise raise the rate to its ceiling.
      policy_lr = jnp.where(warming_up, 0.0, lr)
      updates, opt_state = optimizer.update(grads, _with_learning_rate(opt_state, policy_lr), trainable)
      trainable = optax.apply_updates(trainable, updates)
      lr = jnp.where(warming_up, lr, next_lr(lr, metrics["train/approx_kl"]))
      return (trainable, opt_state, lr), metrics

    def one_epoch(carry, key):
      perm = jax.random.permutation(key, size)
      shuffled = jax.tree.map(lambda x: x[perm].reshape((p.num_minibatches, -1) + x.shape[1:]), samples)
      return jax.lax.scan(minibatch_step, carry, shuffled)

    (trainable, opt_state, lr), metrics = jax.lax.scan(
        one_epoch, (trainable, opt_state, lr), jax.random.split(key, p.num_updates_per_batch))
    return trainable, opt_state, lr, jax.tree.map(jnp.mean, metrics)

  return sgd


def make_train_step(config, env: t1.T1Env, nets: networks.Networks, mesh: Mesh | None = None):
  """Returns (init_fn(rng) -> TrainState, train_step(TrainState) -> (TrainState, metrics)).

  `init_fn` is jitted and places its output on `mesh` (default: all devices). `train_step` is pure; jit it
  with `jit_steps`, which scans it and donates the state.
  """
  mesh = make_mesh() if mesh is None else mesh
  p = config.ppo
  optimizer = make_optimizer(p)
  per_step = config.num_envs * p.unroll_length
  sgd = make_sgd(p, nets, optimizer)
  targets = (_vector_targets if config.network.vector_critic
             else functools.partial(_scalar_targets, only_positive=config.reward.only_positive,
                                    signed_when_still=config.reward.signed_when_still))

  def init(rng):
    k_params, k_env, k_state = jax.random.split(rng, 3)
    params = networks.init_params(nets, k_params, env.observation_size, env.action_size)
    env_state = jax.vmap(env.reset)(jax.random.split(k_env, config.num_envs), jnp.zeros(config.num_envs))
    params = jax.tree.map(_strong, params)  # a weakly typed leaf would make the 2nd call recompile
    return TrainState(params=params, opt_state=optimizer.init(_trainable(params)), env_state=env_state,
                      rng=k_state, env_steps=brax_types.UInt64(hi=0, lo=0), iteration=jnp.zeros((), jnp.int32),
                      learning_rate=jnp.asarray(p.learning_rate, jnp.float32), curriculum=jnp.zeros(()))

  sharding = state_sharding(jax.eval_shape(init, jax.random.PRNGKey(0)), mesh)
  init_fn = jax.jit(init, out_shardings=sharding)

  def train_step(state: TrainState):
    k_rollout, k_sgd, k_next = jax.random.split(state.rng, 3)
    # ------------------------------------------------------------------ curriculum (written into the envs)
    level = jnp.clip(_to_float(state.env_steps) / config.num_timesteps, 0.0, 1.0)
    env_state = jax.vmap(env.set_curriculum)(state.env_state, jnp.full((config.num_envs,), level))
    # ------------------------------------------------------------------ rollout
    env_state, data = unroll(env, nets, state.params, env_state, k_rollout, p.unroll_length)
    # ------------------------------------------------------------------ GAE, once per rollout
    reward, combine = targets(data, env.dt)
    advantage, returns = compute_gae(reward, data.value, data.next_value, data.done, data.truncation,
                                     p.discounting, p.gae_lambda)
    flat = lambda x: x.reshape((-1,) + x.shape[2:])
    samples = Samples(obs=jax.tree.map(flat, data.obs), action=flat(data.action), log_prob=flat(data.log_prob),
                      advantage=flat(combine(advantage)), target_value=flat(returns))
    # ------------------------------------------------------------------ SGD: epochs x minibatches
    trainable, opt_state, lr, loss_metrics = sgd(
        _trainable(state.params), state.opt_state, state.learning_rate, state.params.normalizer, samples, k_sgd,
        state.iteration < p.critic_warmup_steps)
    # ------------------------------------------------------------------ normalizer (after SGD, see module doc)
    normalizer = running_statistics.update(state.params.normalizer, data.obs, std_min_value=NORMALIZER_STD_MIN)
    params = trainable.replace(normalizer=normalizer)
    new_state = TrainState(params=params, opt_state=opt_state, env_state=env_state, rng=k_next,
                           env_steps=state.env_steps + per_step, iteration=state.iteration + 1,
                           learning_rate=lr, curriculum=level)
    metrics = {**loss_metrics, **rollout_metrics(data, env.dt, returns), "curriculum/level": level,
               "train/policy_std": jnp.mean(jnp.exp(params.log_std)), "train/learning_rate": lr}
    return new_state, metrics

  return init_fn, train_step


def unroll(env: t1.T1Env, nets: networks.Networks, params: networks.PolicyParams, env_state: t1.EnvState,
           key: jax.Array, unroll_length: int):
  """lax.scan of `unroll_length` vmapped policy + env steps; returns (env_state, Transition [T, B, ...])."""
  step, reset = jax.vmap(env.step), jax.vmap(env.auto_reset)

  def one_step(state: t1.EnvState, key):
    norm = networks.normalize(params, state.obs)
    mean = networks.action_mean(nets, params, norm, networks.encode(nets, params, norm))
    action = mean + jnp.exp(params.log_std) * jax.random.normal(key, mean.shape)
    nxt = step(state, action)
    # V of the pre-reset next observation: the bootstrap of a truncated episode.
    next_value = networks.value(nets, params, networks.normalize(params, nxt.obs))
    transition = Transition(
        obs=state.obs, action=action, log_prob=log_prob(action, mean, params.log_std),
        value=networks.value(nets, params, norm), next_value=next_value, reward=nxt.reward,
        preference=nxt.info.preference, done=nxt.done, truncation=nxt.truncation, metrics=nxt.metrics)
    return reset(nxt), transition

  return jax.lax.scan(one_step, env_state, jax.random.split(key, unroll_length))


def _scalar_targets(data: Transition, dt: float, only_positive: bool, signed_when_still: bool):
  """PPO reward dt * w . r as a [T, B, 1] target of the single value head: clipped at 0 if `only_positive`,
  except at steps taken under a zero command if `signed_when_still`."""
  clip = only_positive
  if only_positive and signed_when_still:
    clip = jnp.any(data.obs["actor"][..., t1.ACTOR_SLICES["command"]] != 0, axis=-1)
  reward = rewards.ppo_reward(data.reward, data.preference, dt, clip)
  return reward[..., None], lambda advantage: advantage[..., 0]


def _vector_targets(data: Transition, dt: float):
  """One target dt * r_k per objective; the advantage is w . A (equal to the scalar one by linearity of GAE)."""
  return dt * data.reward, lambda advantage: jnp.sum(data.preference * advantage, axis=-1)


def rollout_metrics(data: Transition, dt: float, returns: jax.Array) -> dict:
  """Env metrics averaged over the rollout, plus episode and fall counts and the critic's fit."""
  metrics = {k: jnp.mean(v) for k, v in data.metrics.items()}
  ended = jnp.sum(data.done)
  metrics["env/episode_length"] = jnp.sum(data.done * data.metrics["env/episode_length"]) / jnp.maximum(ended, 1.0)
  metrics["env/episodes"] = ended
  metrics["env/falls"] = jnp.sum(data.metrics["env/fall"])
  metrics["env/nan_resets"] = jnp.sum(data.metrics["env/nan"])
  total = rewards.scalarize(data.reward, data.preference, dt)
  metrics["reward/total"] = jnp.mean(total)
  metrics["reward/negative_fraction"] = jnp.mean((total < 0).astype(jnp.float32))  # what only_positive zeroes
  metrics["train/explained_variance"] = 1.0 - jnp.var(returns - data.value) / (jnp.var(returns) + 1e-8)
  return metrics


def _strong(x):
  return jnp.asarray(x, dtype=jnp.result_type(x))


def _to_float(x: brax_types.UInt64) -> jax.Array:
  return x.hi.astype(jnp.float32) * 4294967296.0 + x.lo.astype(jnp.float32)


def jit_steps(train_step: Callable, sharding: TrainState, steps: int):
  """jit of a lax.scan of `steps` train steps, state donated; metrics come back stacked [steps]."""
  def many(state):
    return jax.lax.scan(lambda s, _: train_step(s), state, None, length=steps)
  return jax.jit(many, in_shardings=(sharding,), out_shardings=(sharding, None), donate_argnums=0)
