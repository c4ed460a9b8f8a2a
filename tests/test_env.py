"""The T1 MJX environment: observation layout, physics of the home pose and of a pull, determinism, NaN reset,
config errors. Compiled functions come from session fixtures (conftest.py)."""
import copy

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from configs import t1 as t1_config
from mjx_morl import config as config_lib
from mjx_morl import robot
from mjx_morl.envs import t1

N = 4


@pytest.fixture(scope="module")
def eval_fns(eval_env):
  return jax.jit(jax.vmap(eval_env.reset)), jax.jit(jax.vmap(eval_env.step)), jax.jit(
      jax.vmap(eval_env.set_conditions))


def _rollout(step_fn, state, steps, action=None):
  action = jnp.zeros((state.reward.shape[0], 12)) if action is None else action
  for _ in range(steps):
    state = step_fn(state, action)
  return state


def test_observation_shapes_and_order(env, reset_fn, smoke_config):
  state = reset_fn(jax.random.split(jax.random.PRNGKey(0), N))
  T = smoke_config.env.history_length
  assert state.obs["actor"].shape == (N, 51) and t1.ACTOR_SIZE == 51
  assert state.obs["history"].shape == (N, T * 51)
  assert state.obs["privileged"].shape == (N, 14) and t1.PRIVILEGED_SIZE == 14
  assert [name for name, _ in t1.ACTOR_FRAME] == [
      "preference", "command", "gravity", "angular_velocity", "gait_signal", "gait_frequency", "joint_pos",
      "joint_vel", "last_action"]
  assert [name for name, _ in t1.PRIVILEGED] == ["com_offset", "mass_offset", "linear_velocity", "height", "force",
                                                 "torque"]
  a, s = state.obs["actor"], t1.ACTOR_SLICES
  np.testing.assert_allclose(a[:, s["preference"]], state.info.preference)
  np.testing.assert_allclose(a[:, s["command"]], state.info.command)
  np.testing.assert_allclose(a[:, s["gait_frequency"]][:, 0], state.info.gait_frequency)
  np.testing.assert_allclose(a[:, s["gravity"]], np.tile([0, 0, -1.0], (N, 1)), atol=0.05)  # upright + noise
  np.testing.assert_allclose(a[:, s["last_action"]], 0.0)
  # The history holds the newest frame last.
  np.testing.assert_allclose(state.obs["history"][:, -51:], a)
  p, ps = state.obs["privileged"], t1.PRIVILEGED_SLICES
  np.testing.assert_allclose(p[:, ps["com_offset"]], state.info.domain.trunk_com_offset)
  np.testing.assert_allclose(p[:, ps["torque"]], state.info.wrench.torque)
  np.testing.assert_allclose(np.linalg.norm(p[:, ps["force"]], axis=1), np.linalg.norm(state.info.wrench.force, axis=1),
                             rtol=1e-5)


def test_home_pose_settles_on_the_feet(eval_env, eval_fns):
  reset, step, _ = eval_fns
  state = _rollout(step, reset(jax.random.split(jax.random.PRNGKey(1), N)), 10)  # 0.2 s, zero action
  home_height = eval_env.mj_model.key("home").qpos[2]
  np.testing.assert_allclose(state.data.qpos[:, 2], home_height, atol=0.02)
  contact = state.data._impl.contact  # pylint: disable=protected-access
  spheres = np.asarray(eval_env._foot_spheres).ravel()  # pylint: disable=protected-access
  for i in range(N):
    touching = {int(g) for (g1, g2), d in zip(np.asarray(contact.geom[i]), np.asarray(contact.dist[i]))
                for g in (g1, g2) if d < 0.005}
    assert set(spheres) <= touching, f"env {i}: foot spheres {set(spheres) - touching} not on the floor"
  assert float(state.done.max()) == 0.0


def test_a_40N_pull_moves_the_robot_along_the_force(eval_fns):
  reset, step, set_conditions = eval_fns
  state = reset(jax.random.split(jax.random.PRNGKey(2), N))  # N envs: the step compiled for N serves
  direction = np.array([[0.0, -1.0], [np.sqrt(0.5), np.sqrt(0.5)], [-1.0, 0.0], [np.sqrt(0.5), -np.sqrt(0.5)]])
  state = set_conditions(state, force=jnp.asarray(40.0 * direction))
  start = np.asarray(state.data.qpos[:, :2])
  state = _rollout(step, state, 15)
  moved = np.asarray(state.data.qpos[:, :2]) - start
  assert np.all(np.linalg.norm(moved, axis=1) > 0.03), moved
  cosine = np.sum(moved * direction, axis=1) / np.linalg.norm(moved, axis=1)
  assert np.all(cosine > 0.9), (moved, cosine)


def test_set_conditions_keeps_the_types_of_the_state(eval_env):
  """A state given new conditions must have the dtypes (weak types too) of a reset one, or a jitted step
  compiles again for it (40 s on a CPU)."""
  types = lambda tree: jax.tree.map(lambda x: (x.shape, x.dtype, x.weak_type), tree)
  state = jax.eval_shape(eval_env.reset, jax.random.PRNGKey(0))
  conditioned = jax.eval_shape(lambda s: eval_env.set_conditions(
      s, preference=(0.5, 1.5, 1.0), command=(0.4, 0.0, 0.2), force=(20.0, 0.0), torque_z=5.0), state)
  standing = jax.eval_shape(lambda s: eval_env.set_conditions(s, command=(0.0, 0.0, 0.0)), state)
  assert types(conditioned) == types(state) and types(standing) == types(state)


def test_reported_torque_and_velocity(eval_env, eval_fns):
  reset, step, _ = eval_fns
  state = reset(jax.random.split(jax.random.PRNGKey(7), N))
  action = jnp.zeros((N, 12)).at[:, 3].set(4.0)  # knee target 1 rad above home: saturates the knee motors
  state = step(state, action)
  limit = np.asarray(eval_env.torque_limit)
  assert np.all(np.abs(state.torque) <= limit + 1e-5)
  np.testing.assert_allclose(state.torque[:, 3], limit[3], rtol=1e-5)
  # Heading-frame velocity: the world velocity rotated by the trunk's yaw.
  rot = np.asarray(state.data.xmat[:, eval_env._trunk])  # pylint: disable=protected-access
  yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
  v = np.asarray(state.data.qvel[:, :2])
  v_heading = np.stack([np.cos(yaw) * v[:, 0] + np.sin(yaw) * v[:, 1], -np.sin(yaw) * v[:, 0] + np.cos(yaw) * v[:, 1]], 1)
  np.testing.assert_allclose(state.velocity[:, :2], v_heading, atol=1e-5)


def test_same_seed_same_trajectory(reset_fn, step_fn):
  keys = jax.random.split(jax.random.PRNGKey(3), N)
  action = 0.3 * jax.random.normal(jax.random.PRNGKey(4), (N, 12))
  runs = [_rollout(step_fn, reset_fn(keys), 5, action) for _ in range(2)]
  for a, b in zip(jax.tree.leaves(runs[0]), jax.tree.leaves(runs[1])):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  other = _rollout(step_fn, reset_fn(jax.random.split(jax.random.PRNGKey(5), N)), 5, action)
  assert not np.allclose(other.data.qpos, runs[0].data.qpos)


def test_penalties_follow_the_curriculum_and_the_bonuses_do_not(env, reset_fn, step_fn, smoke_config):
  # The same state and action at curriculum 0 and at full curriculum: the same physics, the penalties of r_r
  # scaled by reward.penalty_curriculum's start at level 0, the positive terms unchanged.
  start, _ = smoke_config.reward.penalty_curriculum
  state = reset_fn(jax.random.split(jax.random.PRNGKey(8), N))
  action = 0.3 * jax.random.normal(jax.random.PRNGKey(9), (N, 12))
  low = step_fn(state, action)
  full = step_fn(jax.vmap(env.set_curriculum)(state, jnp.ones(N)), action)
  np.testing.assert_array_equal(np.asarray(low.data.qpos), np.asarray(full.data.qpos))
  for name, scale in env.scales.items():
    a, b = np.asarray(low.metrics[f"reward/{name}"]), np.asarray(full.metrics[f"reward/{name}"])
    np.testing.assert_allclose(a, (start if scale < 0 else 1.0) * b, rtol=1e-5, atol=1e-7, err_msg=name)
  assert np.any(np.asarray(full.metrics["reward/action_rate"]) < 0)


def test_nan_state_is_reset_and_counted(env, reset_fn, step_fn):
  state = reset_fn(jax.random.split(jax.random.PRNGKey(6), N))
  state = step_fn(state, jnp.zeros((N, 12)))
  qvel = state.data.qvel.at[1].set(jnp.nan)
  state = step_fn(state.replace(data=state.data.replace(qvel=qvel)), jnp.zeros((N, 12)))
  np.testing.assert_array_equal(state.metrics["env/nan"], [0, 1, 0, 0])
  np.testing.assert_array_equal(state.done, [0, 1, 0, 0])
  assert np.all(np.isfinite(state.reward)) and all(np.all(np.isfinite(v)) for v in state.obs.values())
  reset = jax.jit(jax.vmap(env.auto_reset))(state)
  np.testing.assert_array_equal(reset.info.step, [2, 0, 2, 2])
  assert np.all(np.isfinite(reset.data.qvel))
  np.testing.assert_allclose(reset.data.qpos[1, 2], env.mj_model.key("home").qpos[2], atol=0.1)


def _config():
  return copy.deepcopy(t1_config.get_config())


@pytest.mark.parametrize("edit,message", [
    (lambda c: c.reward.update(dict(tracking_sigma=-0.25)), "tracking_sigma"),
    (lambda c: c.reward.update(dict(yaw_tracking_sigma=-0.05)), "yaw_tracking_sigma"),
    (lambda c: c.env.update(dict(mode="pareto")), "env.mode"),
    (lambda c: c.env.update(dict(joint_names=t1_config.LEG_JOINTS[::-1])), "joint_names"),
    (lambda c: c.env.update(dict(terrain="ice")), "env.terrain"),
    (lambda c: c.env.update(dict(ctrl_dt=0.015)), "ctrl_dt"),
    (lambda c: c.perturb.update(dict(force_warmup=1.5)), "force_warmup"),
    (lambda c: c.perturb.update(dict(still_push_scale=-1.0)), "still_push_scale"),
    (lambda c: c.reward.update(dict(penalty_curriculum=(2.0, 0.25))), "penalty_curriculum"),
    (lambda c: c.reward.update(dict(stand_below=-0.1)), "stand_below"),
    (lambda c: c.reward.update(dict(stand_delay_s=-0.5)), "stand_delay_s"),
    (lambda c: c.reward.update(dict(stand_after_push_s=-1.0)), "stand_after_push_s"),
    (lambda c: c.reward.update(dict(stance_gain_per_w_f=-0.5)), "stance_gain_per_w_f"),
    (lambda c: c.env.update(dict(solver_iterations=0)), "solver_iterations"),
    # 9 substeps of delay fit 10 substeps of 2 ms, not the 5 of a 4 ms physics step
    (lambda c: c.env.update(dict(sim_dt=0.004)), r"action_delay_substeps.*\(0, 4\)"),
    (lambda c: c.reward.scales.update(dict(survival=0.0)) or c.reward.update(dict(
        scales=dict(c.reward.scales, feet_flap=1.0))), "feet_flap"),
])
def test_bad_config_values_raise_clear_errors(edit, message):
  c = _config()
  c.unlock()
  edit(c)
  with pytest.raises(ValueError, match=message):
    t1.T1Env(c.env, c.reward, c.perturb)


def test_coarser_physics_step_builds_with_a_delay_that_fits():
  c = _config()
  c.env.sim_dt = 0.004
  c.perturb.action_delay_substeps = (0, 4)
  assert t1.T1Env(c.env, c.reward, c.perturb).n_substeps == 5


def test_zero_command_stands_unless_stand_when_still_is_off(eval_fns, smoke_config):
  """A zero command stops the gait clock (Booster Gym's standing); with stand_when_still=False it keeps running."""
  reset, _, _ = eval_fns
  state = jax.tree.map(lambda x: x[0], reset(jax.random.split(jax.random.PRNGKey(2), N)))
  zero, walk = jnp.zeros(3), jnp.array([0.5, 0.0, 0.0])
  default_f = 0.5 * sum(smoke_config.env.gait_frequency)
  c = copy.deepcopy(smoke_config)  # each env copies the sections it is built from, so one copy serves all four
  c.env.stand_when_still = True
  standing = t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)
  c.env.stand_when_still = False
  stepping = t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)
  assert float(standing.set_conditions(state, command=zero).info.gait_frequency) == 0.0
  assert float(standing.set_conditions(state, command=walk).info.gait_frequency) == pytest.approx(default_f)
  assert float(stepping.set_conditions(state, command=zero).info.gait_frequency) == pytest.approx(default_f)
  # Training: still commands (zero) keep a sampled frequency in the range when the robot steps in place.
  c.env.still_probability = 1.0
  still_stepping = t1.T1Env(c.env, c.reward, c.perturb)
  c.env.stand_when_still = True
  still_standing = t1.T1Env(c.env, c.reward, c.perturb)
  for key in jax.random.split(jax.random.PRNGKey(3), 4):
    command, _, frequency = still_stepping._sample_command(key)  # pylint: disable=protected-access
    assert float(jnp.abs(command).max()) == 0.0
    assert c.env.gait_frequency[0] <= float(frequency) <= c.env.gait_frequency[1]
    assert float(still_standing._sample_command(key)[2]) == 0.0  # pylint: disable=protected-access


def test_stand_cue_pays_feet_stance_only_at_zero_command_without_force(eval_fns, smoke_config):
  """reward.stand_below: zero command and |k F| below it make the robot one to stand, whatever its gait clock."""
  reset, _, _ = eval_fns
  state = jax.tree.map(lambda x: x[0], reset(jax.random.split(jax.random.PRNGKey(2), N)))
  c = copy.deepcopy(smoke_config)
  c.reward.stand_below = 0.1
  c.reward.scales.feet_stance = 1.0
  env = t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)

  def stance(command, force):
    s = env.set_conditions(state, command=jnp.asarray(command), force=jnp.asarray(force), torque_z=0.0)
    k = env._kinematics(s.data, s.info)  # pylint: disable=protected-access
    _, terms, _ = env._rewards(k, s.info, jnp.zeros(12), env.default_pose, s.info)  # pylint: disable=protected-access
    assert float(s.info.gait_frequency) > 0  # the clock runs: stand_when_still is off in the smoke config
    return float(terms["feet_stance"]), float(jnp.min(k["feet_contact"]))

  assert stance([0.0, 0.0, 0.0], [0.0, 0.0]) == (1.0, 1.0)  # the reset pose stands on both feet
  assert stance([0.0, 0.0, 0.0], [2.0, 0.0]) == (1.0, 1.0)  # 2 N: |k F| = 0.06 m/s, still to stand
  assert stance([0.0, 0.0, 0.0], [20.0, 0.0])[0] == 0.0  # a pull to follow
  assert stance([0.5, 0.0, 0.0], [0.0, 0.0])[0] == 0.0  # a command to walk


def _still_episode(eval_fns, smoke_config, seed, feet_stance, **reward):
  """An evaluation env with `reward` keys and a feet_stance scale set, one of its episodes at zero command and no
  force, and that episode's kinematics."""
  reset, _, set_conditions = eval_fns
  c = copy.deepcopy(smoke_config)
  c.reward.update(reward)
  c.reward.scales.feet_stance = feet_stance
  env = t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)
  state = jax.tree.map(lambda x: x[0], set_conditions(reset(jax.random.split(jax.random.PRNGKey(seed), N)),
                                                      command=jnp.zeros((N, 3)), force=jnp.zeros((N, 2)),
                                                      torque_z=jnp.zeros(N)))
  return env, state, env._kinematics(state.data, state.info)  # pylint: disable=protected-access


@pytest.mark.parametrize("gain", [0.0, 1.5])
def test_stance_gain_pays_the_compliant_end_more_to_stand(eval_fns, smoke_config, gain):
  """reward.stance_gain_per_w_f: feet_stance pays (1 + gain w_f) times its scale; 0 pays every preference alike."""
  env, state, k = _still_episode(eval_fns, smoke_config, 5, 2.0, stand_below=0.1, stance_gain_per_w_f=gain)

  def paid(w_f):
    s = env.set_conditions(state, preference=jnp.array([2.0 - w_f, w_f, 1.0]))
    _, terms, _ = env._rewards(k, s.info, jnp.zeros(12), env.default_pose, s.info)  # pylint: disable=protected-access
    return float(terms["feet_stance"])

  assert [paid(w_f) for w_f in (0.0, 1.0, 2.0)] == pytest.approx([2.0 * (1.0 + gain * w_f) for w_f in (0.0, 1.0, 2.0)])


def test_stand_delay_pays_feet_stance_once_the_cue_has_held(eval_fns, smoke_config):
  """reward.stand_delay_s: to stand once the cue has held that long (2 policy steps here); a command resets it."""
  reset, _, set_conditions = eval_fns
  c = copy.deepcopy(smoke_config)
  c.reward.stand_below = 0.1
  c.reward.stand_delay_s = 2 * c.env.ctrl_dt
  c.reward.scales.feet_stance = 1.0
  step = jax.jit(jax.vmap(t1.T1Env(c.env, c.reward, c.perturb, evaluation=True).step))
  state = set_conditions(reset(jax.random.split(jax.random.PRNGKey(3), N)), command=jnp.zeros((N, 3)),
                         force=jnp.zeros((N, 2)), torque_z=jnp.zeros(N))
  action = jnp.zeros((N, 12))
  paid = []
  for held in (1, 2, 3):
    state = step(state, action)
    np.testing.assert_array_equal(state.info.stand_steps, held)
    paid.append(np.asarray(state.metrics["reward/feet_stance"]))
  np.testing.assert_array_equal(paid[0], 0.0)
  np.testing.assert_array_equal(paid[1], 0.0)
  np.testing.assert_array_equal(paid[2], 1.0)  # the third step of the cue: both feet still down from the reset pose
  walking = step(set_conditions(state, command=jnp.tile(jnp.array([0.5, 0.0, 0.0]), (N, 1))), action)
  np.testing.assert_array_equal(walking.info.stand_steps, 0)
  np.testing.assert_array_equal(walking.metrics["reward/feet_stance"], 0.0)


@pytest.mark.parametrize("after_push_steps", [0, 3])
def test_a_push_stops_standing_for_stand_after_push_s(eval_fns, smoke_config, after_push_steps):
  """reward.stand_after_push_s: a push lets the robot step unpaid by feet_stance for that long; 0 changes nothing."""
  dt = smoke_config.env.ctrl_dt
  env, state, k = _still_episode(eval_fns, smoke_config, 4, 1.0, stand_below=0.1, stand_delay_s=2 * dt,
                                 stand_after_push_s=after_push_steps * dt)
  info = state.info.replace(stand_steps=jnp.asarray(10, jnp.int32))  # standing for a while, both feet down

  def paid(info, pushed):
    previous = info.replace(push_timer=jnp.asarray(1 if pushed else 100, jnp.int32))
    _, terms, steps = env._rewards(k, info, jnp.zeros(12), env.default_pose, previous)  # pylint: disable=protected-access
    return float(terms["feet_stance"]), info.replace(stand_steps=steps)

  assert paid(info, pushed=False)[0] == 1.0
  stance, info = paid(info, pushed=True)
  stances = [stance]
  for _ in range(after_push_steps + 1):
    stance, info = paid(info, pushed=False)
    stances.append(stance)
  # Unpaid on the push's step and the after_push_steps - 1 after it, then paid again.
  assert stances == [0.0] * after_push_steps + [1.0] * (len(stances) - after_push_steps)


def test_pushes_at_zero_command_follow_still_push_scale(reset_fn, smoke_config):
  """perturb.still_push_scale: a push kicks a robot commanded to stand that much harder than a walking one."""
  c = copy.deepcopy(smoke_config)
  c.perturb.update(dict(push_velocity=(0.5, 0.5), still_push_scale=3.0))
  env = t1.T1Env(c.env, c.reward, c.perturb)
  state = jax.tree.map(lambda x: x[0], reset_fn(jax.random.split(jax.random.PRNGKey(5), 1)))
  info = state.info.replace(push_timer=jnp.asarray(1, jnp.int32))  # this step pushes
  rngs = jax.random.split(jax.random.PRNGKey(6), 200)

  def kick_speed(command):
    push = jax.vmap(lambda k: env._apply_push(state.data, info.replace(command=command), k))  # pylint: disable=protected-access
    return np.linalg.norm(np.asarray(push(rngs).qvel[:, 0:2] - state.data.qvel[0:2]), axis=1)

  walking, still = kick_speed(jnp.array([0.5, 0.0, 0.0])), kick_speed(jnp.zeros(3))
  assert walking.max() <= 0.5 + 1e-5 and still.max() <= 1.5 + 1e-5
  np.testing.assert_allclose(still, 3.0 * walking, rtol=1e-4)  # the same draws, scaled


def test_pulls_follow_the_heading_in_training_only(reset_fn, smoke_config):
  """perturb.force_follows_heading turns a training env's held force with the trunk; evaluation's stays put."""
  c = copy.deepcopy(smoke_config)
  c.perturb.force_follows_heading = True
  following, evaluating = (t1.T1Env(c.env, c.reward, c.perturb, evaluation=e) for e in (False, True))
  state = jax.tree.map(lambda x: x[0], reset_fn(jax.random.split(jax.random.PRNGKey(5), 1)))
  info = state.info.replace(wrench=state.info.wrench.replace(force=jnp.array([20.0, 0.0, 0.0])))
  yaw = jnp.asarray(np.pi / 2)
  world = lambda env: np.asarray(env._world_force(yaw, info))  # pylint: disable=protected-access
  np.testing.assert_allclose(world(following), [0.0, 20.0, 0.0], atol=1e-5)
  np.testing.assert_array_equal(world(evaluating), [20.0, 0.0, 0.0])
  c.perturb.force_follows_heading = False
  np.testing.assert_array_equal(world(t1.T1Env(c.env, c.reward, c.perturb)), [20.0, 0.0, 0.0])


def test_env_keeps_its_own_copy_of_the_config():
  """Editing a ConfigDict after building an env must not change the env (it reads cfg on every sample)."""
  c = _config()
  env = t1.T1Env(c.env, c.reward, c.perturb)
  c.env.stand_when_still = not c.env.stand_when_still
  c.perturb.force_range = (1.0, 1.0)
  c.reward.tracking_sigma = 9.0
  fresh = _config()
  assert env.cfg.stand_when_still == fresh.env.stand_when_still
  assert tuple(env.perturb_cfg.force_range) == tuple(fresh.perturb.force_range)
  assert env.reward_cfg.tracking_sigma == fresh.reward.tracking_sigma


def test_solver_iterations_reach_the_mjx_model():
  c = _config()
  c.env.update(dict(solver_iterations=1, ls_iterations=4))
  env = t1.T1Env(c.env, c.reward, c.perturb)
  assert (env.mjx_model.opt.iterations, env.mjx_model.opt.ls_iterations) == (1, 4)
  assert (env.mj_model.opt.iterations, env.mj_model.opt.ls_iterations) == (1, 4)
  file_opt = robot.load_model("flat").opt  # what configs stored before the fields existed ran with
  before = config_lib.BEFORE_FIELD
  assert (file_opt.iterations, file_opt.ls_iterations) == (before["env.solver_iterations"], before["env.ls_iterations"])


def test_curriculum_scene_switches_ground_without_rebuilding():
  c = _config()
  c.env.terrain = "curriculum"
  env = t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)
  ground = env._ground  # pylint: disable=protected-access
  flat = env._randomized_model(t1.perturbations.nominal_domain(env._nominal), jnp.asarray(False))  # pylint: disable=protected-access
  rough = env._randomized_model(t1.perturbations.nominal_domain(env._nominal), jnp.asarray(True))  # pylint: disable=protected-access
  assert float(flat.geom_pos[ground[1], 2]) == 0.0 and float(flat.geom_pos[ground[0], 2]) < -0.5
  assert float(rough.geom_pos[ground[1], 2]) < -0.5 and abs(float(rough.geom_pos[ground[0], 2])) < 0.1
  assert robot.FLAT_FLOOR == env.mj_model.geom(ground[1]).name
