"""Reward kernels, the velocity-resistance model and the scalarization (pure functions, no physics)."""
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_morl import rewards


def test_compliance_kernel_is_one_exactly_at_equivalent_velocity():
  k, k_tau = 0.03, 0.15
  force, torque_z = jnp.array([20.0, -10.0, 0.0]), jnp.array(4.0)
  v_ext = rewards.force_equivalent_velocity(force, torque_z, k, k_tau)
  np.testing.assert_allclose(v_ext, [0.6, -0.3, 0.6], rtol=1e-6)
  assert float(rewards.velocity_kernel(v_ext, v_ext, 0.25, 0.5, 0.25)) == 1.0
  off = v_ext + jnp.array([0.1, 0.0, 0.0])
  assert float(rewards.velocity_kernel(off, v_ext, 0.25, 0.5, 0.25)) < 1.0


@pytest.mark.parametrize("yaw_sigma", [0.25, 0.02])
def test_kernel_matches_formula_and_weights_yaw(yaw_sigma):
  v, target = jnp.array([0.5, 0.1, 0.2]), jnp.array([1.0, 0.0, 0.0])
  sigma, yaw_w = 0.25, 0.5
  planar = np.exp(-(0.25 + 0.01) / sigma)
  yaw = np.exp(-0.04 / yaw_sigma)
  expected = (planar + yaw_w * yaw) / (1 + yaw_w)
  np.testing.assert_allclose(rewards.velocity_kernel(v, target, sigma, yaw_w, yaw_sigma), expected, rtol=1e-6)


def test_scalarize_is_dt_times_weighted_sum():
  r = jnp.array([[1.0, 0.5, -2.0], [0.0, 1.0, 3.0]])
  w = jnp.array([[2.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
  np.testing.assert_allclose(rewards.scalarize(r, w, 0.02), [0.0, 0.08], atol=1e-7)


def test_ppo_reward_clips_only_when_asked():
  r = jnp.array([[1.0, 0.5, -2.0], [0.0, 1.0, 3.0]])
  w = jnp.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
  np.testing.assert_allclose(rewards.ppo_reward(r, w, 0.02, clip=False), [-0.01, 0.08], atol=1e-7)
  np.testing.assert_allclose(rewards.ppo_reward(r, w, 0.02, clip=True), [0.0, 0.08], atol=1e-7)
  np.testing.assert_allclose(rewards.ppo_reward(-r, w, 0.02, clip=jnp.array([True, False])), [0.01, -0.08], atol=1e-7)


def test_unknown_reward_term_is_named():
  with pytest.raises(ValueError, match="feet_swingg"):
    rewards.active_scales({"feet_swingg": 1.0, "survival": 0.25})


def test_zero_scales_are_dropped():
  assert rewards.active_scales({"survival": 0.25, "power": 0.0}) == {"survival": 0.25}


def test_feet_swing_rewards_the_swinging_foot_only_in_its_window():
  base = dict(swing_window=0.2, gait_frequency=jnp.array(1.5), stand=jnp.array(0.0))
  left_swing = dict(base, gait_phase=jnp.array(0.25), feet_contact=jnp.array([0.0, 1.0]))
  assert float(rewards.feet_swing(left_swing)) == 1.0
  assert float(rewards.feet_swing(dict(left_swing, feet_contact=jnp.array([1.0, 1.0])))) == 0.0
  assert float(rewards.feet_swing(dict(left_swing, gait_frequency=jnp.array(0.0)))) == 0.0
  assert float(rewards.feet_swing(dict(left_swing, gait_phase=jnp.array(0.5)))) == 0.0
  assert float(rewards.feet_swing(dict(left_swing, stand=jnp.array(1.0)))) == 0.0


def test_stand_cue_needs_zero_command_and_little_force():
  still, slow = jnp.zeros(3), jnp.array([0.0, 0.0, 0.1])
  assert float(rewards.stand_cue(still, jnp.array([0.05, 0.0, 0.0]), 0.1)) == 1.0
  assert float(rewards.stand_cue(still, jnp.array([0.3, 0.0, 0.0]), 0.1)) == 0.0  # a 10 N pull: step
  assert float(rewards.stand_cue(still, jnp.array([0.0, 0.0, 0.45]), 0.1)) == 0.0  # a 3 N m twist
  assert float(rewards.stand_cue(slow, jnp.zeros(3), 0.1)) == 0.0  # a command: walk
  assert float(rewards.stand_cue(still, jnp.zeros(3), 0.0)) == 0.0  # stand_below 0: never


def test_feet_stance_pays_both_feet_down_only_when_to_stand():
  s = dict(feet_contact=jnp.array([1.0, 1.0]), stand=jnp.array(1.0), stance_weight=jnp.array(1.0))
  assert float(rewards.feet_stance(s)) == 1.0
  assert float(rewards.feet_stance(dict(s, stance_weight=jnp.array(3.0)))) == 3.0
  assert float(rewards.feet_stance(dict(s, feet_contact=jnp.array([1.0, 0.0])))) == 0.0
  assert float(rewards.feet_stance(dict(s, stand=jnp.array(0.0)))) == 0.0


def test_penalty_curriculum_scales_only_the_penalties():
  s = dict(height=jnp.array(0.5), height_target=0.66, gravity=jnp.array([0.1, 0.0, -0.99]))
  scales = {"survival": 0.25, "base_height": -20.0, "orientation": -5.0}
  full, _ = rewards.regularization(s, scales)
  penalties = -20.0 * 0.16**2 - 5.0 * 0.01
  np.testing.assert_allclose(full, 0.25 + penalties, rtol=1e-5)
  tenth, terms = rewards.regularization(s, scales, 0.1)
  np.testing.assert_allclose(tenth, 0.25 + 0.1 * penalties, rtol=1e-5)
  assert float(terms["survival"]) == 0.25
  np.testing.assert_allclose(
      rewards.penalty_scale(jnp.array([0.0, 0.125, 0.25, 0.9]), 0.1, 0.25), [0.1, 0.55, 1.0, 1.0], rtol=1e-6)
  np.testing.assert_allclose(rewards.penalty_scale(jnp.array([0.0, 0.5]), 0.1, 0.0), [1.0, 1.0])
