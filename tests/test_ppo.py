"""PPO: GAE against hand-computed values, losses, the compiled train step, and data-parallel sharding."""
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from mjx_morl import networks, ppo, train
from mjx_morl.envs import t1

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_gae_hand_computed_with_truncation_and_termination():
  # gamma = lambda = 0.5. t=1 is truncated (bootstrap with the pre-reset next value 4), t=3 terminates.
  #   delta = [1 + .5*2 - 0, 1 + .5*4 - 1, 2 + .5*2 - 0, 1 + 0 - 2] = [2, 2, 3, -1]
  #   A3 = -1, A2 = 3 + .25*A3 = 2.75, A1 = 2 (episode ends), A0 = 2 + .25*A1 = 2.5
  reward = jnp.array([[1.0], [1.0], [2.0], [1.0]])
  value = jnp.array([[0.0], [1.0], [0.0], [2.0]])
  next_value = jnp.array([[2.0], [4.0], [2.0], [8.0]])
  done = jnp.array([[0.0], [1.0], [0.0], [1.0]])
  truncation = jnp.array([[0.0], [1.0], [0.0], [0.0]])
  advantage, returns = ppo.compute_gae(reward, value, next_value, done, truncation, 0.5, 0.5)
  np.testing.assert_allclose(advantage[:, 0], [2.5, 2.0, 2.75, -1.0], rtol=1e-6)
  np.testing.assert_allclose(returns[:, 0], [2.5, 3.0, 2.75, 1.0], rtol=1e-6)


def _numpy_gae(r, v, nv, done, trunc, gamma, lam):
  adv, acc = np.zeros_like(r), np.zeros_like(r[0])
  for t in reversed(range(len(r))):
    bootstrap = nv[t] * (1 - done[t] * (1 - trunc[t]))
    acc = r[t] + gamma * bootstrap - v[t] + gamma * lam * (1 - done[t]) * acc
    adv[t] = acc
  return adv


def test_gae_vector_matches_numpy_and_scalarizes_linearly():
  rng = np.random.default_rng(0)
  T, B, K = 7, 5, 3
  r, v, nv = (rng.normal(size=(T, B, K)).astype(np.float32) for _ in range(3))
  done = (rng.random((T, B)) < 0.3).astype(np.float32)
  trunc = done * (rng.random((T, B)) < 0.5)
  adv, _ = ppo.compute_gae(r, v, nv, done, trunc, 0.9, 0.8)
  np.testing.assert_allclose(adv, _numpy_gae(r, v, nv, done[..., None], trunc[..., None], 0.9, 0.8), atol=1e-5)
  # w . A of the vector critic equals the scalar GAE of w . r with w . V (GAE is linear), as long as w is
  # constant within an episode, as the env's per-episode preference is.
  w = np.broadcast_to(rng.random((1, B, K)), (T, B, K)).astype(np.float32)
  scalar, _ = ppo.compute_gae((w * r).sum(-1), (w * v).sum(-1), (w * nv).sum(-1), done, trunc, 0.9, 0.8)
  np.testing.assert_allclose(scalar, (w * np.asarray(adv)).sum(-1), atol=1e-5)


def test_signed_when_still_clips_only_steps_under_a_command():
  T, B = 3, 2
  actor = np.zeros((T, B, t1.ACTOR_SIZE), np.float32)
  actor[:, 1, t1.ACTOR_SLICES["command"]] = [0.5, 0.0, 0.0]  # env 1 walks, env 0 is told to stand
  reward = jnp.broadcast_to(jnp.array([0.1, 0.1, -1.0]), (T, B, 3))  # dt * w . r = -0.016 per step
  data = ppo.Transition(obs={"actor": jnp.asarray(actor)}, action=None, log_prob=None, value=None, next_value=None,
                        reward=reward, preference=jnp.ones((T, B, 3)), done=None, truncation=None, metrics={})
  total = -0.8 * 0.02
  for signed_when_still, expected in ((True, [total, 0.0]), (False, [0.0, 0.0])):
    target, _ = ppo._scalar_targets(data, 0.02, only_positive=True, signed_when_still=signed_when_still)
    np.testing.assert_allclose(target[..., 0], np.broadcast_to(expected, (T, B)), atol=1e-7)
  target, _ = ppo._scalar_targets(data, 0.02, only_positive=False, signed_when_still=False)
  np.testing.assert_allclose(target[..., 0], total, atol=1e-7)


def test_adaptive_kl_rule():
  lr = jnp.float32(1e-3)
  assert float(ppo.adaptive_kl_learning_rate(lr, 0.05, 0.01)) == pytest.approx(1e-3 / 1.5)
  assert float(ppo.adaptive_kl_learning_rate(lr, 0.001, 0.01)) == pytest.approx(1.5e-3)
  assert float(ppo.adaptive_kl_learning_rate(lr, 0.01, 0.01)) == pytest.approx(1e-3)
  assert float(ppo.adaptive_kl_learning_rate(jnp.float32(1e-2), 0.0, 0.01)) == pytest.approx(1e-2)


def test_kl_schedule_sets_only_the_policy_learning_rate(smoke_config, env):
  # The schedule's rate reaches the encoder, actor and log_std; the critic and decoder keep
  # ppo.value_learning_rate, so a policy rate of 0 freezes the policy and nothing else.
  c = smoke_config
  nets = networks.make_networks(c.network, env.observation_size, env.action_size, env.num_objectives)
  trainable = ppo._trainable(networks.init_params(nets, jax.random.PRNGKey(1), env.observation_size,
                                                  env.action_size))
  optimizer = ppo.make_optimizer(c.ppo)
  grads = jax.tree.map(jnp.ones_like, trainable)
  for policy_lr in (0.0, 1e-3):
    updates, _ = optimizer.update(grads, ppo._with_learning_rate(optimizer.init(trainable), policy_lr), trainable)
    moved = {name: float(optax.tree.norm(getattr(updates, name))) for name in ppo.PARAM_GROUPS}
    for name, group in ppo.PARAM_GROUPS.items():
      if group == "value" or policy_lr > 0:
        assert moved[name] > 0, (policy_lr, name)
      else:
        assert moved[name] == 0, (policy_lr, name)
  # Adam's first step moves every parameter by its group's rate (gradients of ones, no clipping at norm 1e9).
  unclipped = c.ppo.copy_and_resolve_references()
  unclipped.max_grad_norm, unclipped.value_learning_rate = 1e9, 3e-4
  optimizer = ppo.make_optimizer(unclipped)
  updates, _ = optimizer.update(grads, ppo._with_learning_rate(optimizer.init(trainable), 2e-3), trainable)
  np.testing.assert_allclose(np.abs(np.asarray(updates.log_std)), 2e-3, rtol=1e-4)
  np.testing.assert_allclose(np.abs(np.asarray(updates.critic["params"]["hidden_0"]["bias"])), 3e-4, rtol=1e-4)


def test_reconstruction_loss_falls_on_fixed_batch(smoke_config, env):
  c = smoke_config
  nets = networks.make_networks(c.network, env.observation_size, env.action_size, env.num_objectives)
  params = networks.init_params(nets, jax.random.PRNGKey(1), env.observation_size, env.action_size)
  n, keys = 64, jax.random.split(jax.random.PRNGKey(2), 3)
  history = jax.random.normal(keys[0], (n, env.observation_size["history"]))
  privileged = history[:, :t1.PRIVILEGED_SIZE] * 2.0 + 0.5  # a function of the history: learnable
  samples = ppo.Samples(
      obs={"actor": jax.random.normal(keys[1], (n, t1.ACTOR_SIZE)), "history": history, "privileged": privileged},
      action=jnp.zeros((n, env.action_size)), log_prob=jnp.zeros(n), advantage=jax.random.normal(keys[2], (n,)),
      target_value=jnp.zeros((n, 1)))
  kwargs = dict(clipping_epsilon=0.2, entropy_cost=0.0, value_loss_coef=0.0, reconstruction_coef=1.0,
                force_reconstruction_coef=1.0)
  rec = lambda p: ppo.ppo_loss(p, nets, samples, **kwargs)[1]
  opt = optax.adam(1e-2)

  normalizer = params.normalizer  # updated from data, never by gradients (as in ppo.make_train_step)
  objective = lambda trainable: (lambda m: m["loss/reconstruction"] + m["loss/force_reconstruction"])(
      rec(trainable.replace(normalizer=normalizer)))

  @jax.jit
  def fit(trainable):
    def step(carry, _):
      p, s = carry
      updates, s = opt.update(jax.grad(objective)(p), s)
      return (optax.apply_updates(p, updates), s), None
    (p, _), _ = jax.lax.scan(step, (trainable, opt.init(trainable)), None, length=200)
    return p.replace(normalizer=normalizer)

  before, after = rec(params), rec(fit(params.replace(normalizer=None)))
  assert float(after["loss/reconstruction"]) < 0.3 * float(before["loss/reconstruction"])
  assert float(after["loss/force_reconstruction"]) < 0.3 * float(before["loss/force_reconstruction"])


def test_critic_warmup_moves_only_the_critic_and_decoder_and_holds_the_kl_schedule(smoke_config, env):
  # A warm-started run's fresh critic gives noise for advantages; while it warms up the seeded policy must not move.
  c = smoke_config
  nets = networks.make_networks(c.network, env.observation_size, env.action_size, env.num_objectives)
  params = networks.init_params(nets, jax.random.PRNGKey(1), env.observation_size, env.action_size)
  n, keys = c.num_envs * c.ppo.unroll_length, jax.random.split(jax.random.PRNGKey(2), 4)
  history = jax.random.normal(keys[0], (n, env.observation_size["history"]))
  samples = ppo.Samples(
      obs={"actor": jax.random.normal(keys[1], (n, t1.ACTOR_SIZE)), "history": history,
           "privileged": history[:, :t1.PRIVILEGED_SIZE]},
      action=jax.random.normal(keys[3], (n, env.action_size)), log_prob=jnp.zeros(n),
      advantage=jax.random.normal(keys[2], (n,)), target_value=jnp.ones((n, 1)))
  optimizer = ppo.make_optimizer(c.ppo)
  sgd = jax.jit(ppo.make_sgd(c.ppo, nets, optimizer))
  trainable, lr = ppo._trainable(params), jnp.float32(1e-3)
  for warming_up in (True, False):
    after, _, next_lr, metrics = sgd(trainable, optimizer.init(trainable), lr, params.normalizer, samples,
                                     jax.random.PRNGKey(3), jnp.asarray(warming_up))
    assert np.isfinite(float(metrics["loss/value"]))
    for name, group in ppo.PARAM_GROUPS.items():
      moved = jax.tree.reduce(lambda a, b: a or b, jax.tree.map(lambda x, y: not np.array_equal(x, y),
                                                                getattr(trainable, name), getattr(after, name)))
      assert moved == (group == "value" or not warming_up), (warming_up, name)
    # Unmoved, the policy's KL is 0: the schedule would raise the rate at every minibatch.
    assert (float(next_lr) == pytest.approx(1e-3)) == warming_up, (warming_up, float(next_lr))


@pytest.fixture(scope="module")
def one_step(fresh_jax_caches, smoke_config):
  """(state before, state after, metrics) of one compiled train step from seed 0, as train.py builds it."""
  built = train.setup(smoke_config)
  state = built.init_fn(jax.random.PRNGKey(smoke_config.seed))
  before = jax.device_get(state)
  after, metrics = built.call(state)
  return before, jax.device_get(after), {k: np.asarray(v) for k, v in jax.device_get(metrics).items()}


def test_train_step_changes_params_and_reports_metrics(smoke_config, one_step):
  before, after, metrics = one_step
  c = smoke_config
  changed = jax.tree.map(lambda a, b: not np.array_equal(a, b), before.params, after.params)
  assert changed.actor and changed.encoder and changed.decoder and changed.critic and changed.log_std
  assert int(after.iteration) == 1 and int(after.env_steps) == c.num_envs * c.ppo.unroll_length
  assert not np.array_equal(before.params.normalizer.mean["actor"], after.params.normalizer.mean["actor"])
  for key in ("loss/policy", "loss/value", "loss/entropy", "loss/reconstruction", "loss/force_reconstruction",
              "train/approx_kl", "train/clip_fraction", "train/explained_variance", "train/policy_std",
              "train/learning_rate", "reward/total", "reward/negative_fraction", "objective/command",
              "env/episode_length", "env/falls", "env/nan_resets", "curriculum/level"):
    assert key in metrics, key
    assert metrics[key].shape == (c.run.steps_per_call,) and np.all(np.isfinite(metrics[key])), key
  assert any(k.startswith("reward/") and k != "reward/total" for k in metrics)
  assert metrics["curriculum/level"][0] == 0.0  # the first rollout runs at env_steps = 0
  assert 0.0 <= metrics["reward/negative_fraction"][0] <= 1.0
  # The vertical force is always 0 N (forces are planar): its std sits at the floor, not at Brax's 1e-6.
  std = np.asarray(after.params.normalizer.std["privileged"])
  assert np.all(std >= ppo.NORMALIZER_STD_MIN * (1 - 1e-6))
  assert std[t1.PRIVILEGED_SLICES["force"]][2] == pytest.approx(ppo.NORMALIZER_STD_MIN)


SHARDED = """
import json, sys, jax, numpy as np
from configs import smoke
from mjx_morl import train
assert jax.device_count() == 4, jax.devices()
c = smoke.get_config()
built = train.setup(c)
state = built.init_fn(jax.random.PRNGKey(c.seed))
shards = [s.data.shape[0] for s in state.env_state.obs["actor"].addressable_shards]
state, _ = built.call(state)
leaves = [np.asarray(x).tolist() for x in jax.tree.leaves(jax.device_get(state.params))]
json.dump({"shards": shards, "leaves": leaves}, open(sys.argv[1], "w"))
"""


def test_sharded_over_4_devices_matches_one_device(one_step, tmp_path):
  env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4", "JAX_PLATFORMS": "cpu",
         "PYTHONPATH": ROOT}
  out = tmp_path / "sharded.json"
  proc = subprocess.run([sys.executable, "-c", SHARDED, str(out)], cwd=ROOT, env=env, capture_output=True,
                        text=True, timeout=900)
  assert proc.returncode == 0, proc.stderr[-3000:]
  result = json.loads(out.read_text())
  assert result["shards"] == [1, 1, 1, 1]  # 4 envs split evenly
  _, after, _ = one_step
  for got, want in zip(result["leaves"], jax.tree.leaves(after.params)):  # float32 sums in another order
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-4, atol=1e-4)
