"""Preference and force sampling follow their distributions (pure functions, many draws)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_morl import perturbations, preferences

N = 4000


def test_morl_preferences_follow_the_paper():
  w = jax.vmap(lambda k: preferences.sample(k, "morl", (1, 1, 1)))(jax.random.split(jax.random.PRNGKey(0), N))
  w = np.asarray(w)
  assert w[:, 0].min() >= 0 and w[:, 0].max() <= 2
  np.testing.assert_allclose(w[:, 0] + w[:, 1], 2.0, atol=1e-6)
  assert w[:, 2].min() >= 1 and w[:, 2].max() <= 2
  np.testing.assert_allclose(w.mean(0), [1.0, 1.0, 1.5], atol=0.05)
  np.testing.assert_allclose(w[:, 0].std(), 2 / np.sqrt(12), atol=0.03)  # uniform on [0, 2]


def test_edge_probability_puts_mass_on_the_evaluated_settings():
  p = 0.3
  w = jax.vmap(lambda k: preferences.sample(k, "morl", (1, 1, 1), p))(jax.random.split(jax.random.PRNGKey(0), N))
  w = np.asarray(w)
  at_end = (w[:, 0] == 0) | (w[:, 0] == 2)
  np.testing.assert_allclose(at_end.mean(), p, atol=0.03)
  np.testing.assert_allclose((w[at_end, 0] == 2).mean(), 0.5, atol=0.05)  # both ends alike
  np.testing.assert_allclose((w[:, 2] == 1).mean(), p, atol=0.03)
  np.testing.assert_allclose(w[:, 0] + w[:, 1], 2.0, atol=1e-6)
  assert w[:, 0].min() >= 0 and w[:, 0].max() <= 2 and w[:, 2].min() >= 1 and w[:, 2].max() <= 2
  # The rest keeps the paper's uniform draws, and p = 0 draws exactly as before the option existed.
  np.testing.assert_allclose(w[~at_end, 0].mean(), 1.0, atol=0.06)
  key = jax.random.PRNGKey(3)
  key_c, key_r = jax.random.split(key)
  w_c, w_r = 2 * jax.random.uniform(key_c), 1 + jax.random.uniform(key_r)
  np.testing.assert_allclose(preferences.sample(key, "morl", (1, 1, 1), 0.0), [w_c, 2 - w_c, w_r], rtol=1e-6)
  with pytest.raises(ValueError, match="preference_edge_probability"):
    preferences.check_mode("morl", (1, 1, 1), 1.5)


@pytest.mark.parametrize("mode,expected", [("baseline", (2, 0, 1)), ("sorl", (1, 1, 1)), ("fixed", (0.5, 1.5, 1.0))])
def test_constant_modes(mode, expected):
  w = preferences.sample(jax.random.PRNGKey(1), mode, (0.5, 1.5, 1.0))
  np.testing.assert_allclose(w, expected)


def test_unknown_mode_is_refused():
  with pytest.raises(ValueError, match="env.mode"):
    preferences.check_mode("pareto", (1, 1, 1))


@pytest.mark.parametrize("level,bound", [(0.0, 50.0), (1.0, 20.0)])
def test_force_range_curriculum_and_release(smoke_config, level, bound):
  cfg = smoke_config.perturb.copy_and_resolve_references()
  cfg.force_warmup = 0.0  # the paper's range alone (the warm-up is tested below)
  sample = jax.vmap(lambda k: perturbations.sample_wrench(k, cfg, jnp.asarray(level), 0.02))
  wrench = sample(jax.random.split(jax.random.PRNGKey(2), N))
  f = np.asarray(wrench.force)
  active = np.any(f != 0, axis=1)
  np.testing.assert_allclose(1 - active.mean(), cfg.no_force_probability, atol=0.03)
  assert np.abs(f[:, :2]).max() <= bound + 1e-4 and np.all(f[:, 2] == 0)
  np.testing.assert_allclose(f[active, :2].std(0), bound / np.sqrt(3), rtol=0.06)  # U(-F, F)
  np.testing.assert_allclose(f[active, :2].mean(0), 0.0, atol=0.05 * bound)
  t = np.asarray(wrench.timer)
  assert t.min() >= round(cfg.force_interval_s[0] / 0.02) and t.max() <= round(cfg.force_interval_s[1] / 0.02)
  tz = np.asarray(wrench.torque)
  assert np.all(tz[:, :2] == 0) and np.abs(tz[:, 2]).max() <= perturbations.interpolate(cfg.torque_range, level) + 1e-5


@pytest.mark.parametrize("level,scale", [(0.0, 0.0), (0.05, 0.5), (0.1, 1.0), (0.3, 1.0)])
def test_force_warmup_scales_the_bounds_up_from_zero(smoke_config, level, scale):
  cfg = smoke_config.perturb.copy_and_resolve_references()
  keys = jax.random.split(jax.random.PRNGKey(3), N)
  sample = lambda c: jax.vmap(lambda k: perturbations.sample_wrench(k, c, jnp.asarray(level), 0.02))(keys)
  cfg.force_warmup = 0.0
  plain = sample(cfg)
  cfg.force_warmup = 0.1
  warmed = sample(cfg)
  np.testing.assert_allclose(warmed.force, scale * np.asarray(plain.force), rtol=1e-5, atol=1e-5)
  np.testing.assert_allclose(warmed.torque, scale * np.asarray(plain.torque), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("still,bound", [(False, 0.6), (True, 1.5)])
def test_pushes_at_zero_command_scale_by_still_push_scale(smoke_config, still, bound):
  cfg = smoke_config.perturb.copy_and_resolve_references()
  cfg.push_velocity, cfg.still_push_scale = (0.0, 0.6), 2.5
  sample = jax.vmap(lambda k: perturbations.push_velocity(k, cfg, jnp.asarray(1.0), jnp.asarray(still)))
  kick = np.asarray(sample(jax.random.split(jax.random.PRNGKey(4), N)))
  speed = np.linalg.norm(kick, axis=1)
  assert np.all(kick[:, 2] == 0) and speed.max() <= bound + 1e-5
  np.testing.assert_allclose(speed.mean(), bound / 2, rtol=0.05)  # U(0, bound) in a uniform direction
  np.testing.assert_allclose(kick[:, :2].mean(0), 0.0, atol=0.03 * bound)


def test_world_force_turns_with_the_heading_only_when_it_follows_it():
  force = jnp.array([10.0, -5.0, 0.0])
  np.testing.assert_array_equal(perturbations.world_force(force, jnp.asarray(0.7), False), force)
  np.testing.assert_allclose(perturbations.world_force(force, jnp.asarray(np.pi / 2), True), [5.0, 10.0, 0.0],
                             atol=1e-5)
  turned = perturbations.world_force(force, jnp.asarray(-2.0), True)
  np.testing.assert_allclose(np.linalg.norm(turned), np.linalg.norm(force), rtol=1e-6)
  np.testing.assert_allclose(perturbations.world_force(turned, jnp.asarray(2.0), True), force, atol=1e-5)
