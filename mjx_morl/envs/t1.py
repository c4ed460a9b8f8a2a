"""The Booster T1 MORL locomotion environment on MJX: pure `reset` / `step`, jittable and vmappable.

One env instance holds only constants (the MJX model, indices, config). Everything that changes lives in
`EnvState`: the MJX data, the observation dict, the reward vector [r_c, r_f, r_r], done flags, metrics and a
typed `EnvInfo` (command, gait, preference, force process, push timer, domain parameters, history, the
curriculum level). The PD law runs at the physics rate inside `step`, so gains are randomized per env and a
deploy loop reproduces it exactly: tau = clip(kp (q_target - q) - kd qdot, -tau_lim, tau_lim).
"""
import copy

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_morl import perturbations, preferences, rewards, robot

ACTOR_FRAME = (  # Table I of the paper, in order
    ("preference", 3), ("command", 3), ("gravity", 3), ("angular_velocity", 3), ("gait_signal", 2),
    ("gait_frequency", 1), ("joint_pos", 12), ("joint_vel", 12), ("last_action", 12))
PRIVILEGED = (
    ("com_offset", 3), ("mass_offset", 1), ("linear_velocity", 3), ("height", 1), ("force", 3), ("torque", 3))
ACTOR_SIZE = sum(n for _, n in ACTOR_FRAME)
PRIVILEGED_SIZE = sum(n for _, n in PRIVILEGED)


def _slices(layout):
  out, start = {}, 0
  for name, n in layout:
    out[name] = slice(start, start + n)
    start += n
  return out


ACTOR_SLICES = _slices(ACTOR_FRAME)
PRIVILEGED_SLICES = _slices(PRIVILEGED)
NEVER = jnp.iinfo(jnp.int32).max // 2  # a timer that does not run out within any episode


@struct.dataclass
class EnvInfo:
  rng: jax.Array
  step: jax.Array  # () int32 policy steps since reset
  curriculum: jax.Array  # () training progress in [0, 1], set by the trainer
  preference: jax.Array  # [3]
  command: jax.Array  # [3] (v_x, v_y, w_z) heading frame
  command_timer: jax.Array  # () int32
  gait_frequency: jax.Array  # () Hz, 0 = stand
  gait_phase: jax.Array  # () in [0, 1)
  wrench: perturbations.Wrench
  push_timer: jax.Array  # () int32
  domain: perturbations.DomainParams
  last_action: jax.Array  # [12]
  last_target: jax.Array  # [12] joint targets of the previous policy step
  last_joint_vel: jax.Array  # [12]
  last_root_vel: jax.Array  # [6]
  last_feet_pos: jax.Array  # [2, 3]
  filtered_velocity: jax.Array  # [3] EMA of (v_x, v_y, w_z), heading frame
  history: jax.Array  # [T, ACTOR_SIZE] most recent frame last
  rough: jax.Array  # () bool, which ground this episode walks on
  stand_steps: jax.Array  # () int32 steps the stand cue has held unbroken (reward.stand_delay_s), cut by a push


@struct.dataclass
class EnvState:
  data: mjx.Data
  obs: dict  # actor [51], history [T * 51], privileged [14]
  reward: jax.Array  # [3] (r_c, r_f, r_r) per second; see rewards.scalarize
  done: jax.Array  # () 1.0 when the episode ended this step (termination or truncation)
  truncation: jax.Array  # () 1.0 when it ended by the time limit or by leaving the terrain
  velocity: jax.Array  # [3] (v_x, v_y, w_z) of the trunk in the heading frame, unfiltered (m/s, rad/s)
  torque: jax.Array  # [12] motor torque applied during the last step, mean over its substeps (N m)
  metrics: dict
  info: EnvInfo


def observation_sizes(history_length: int) -> dict:
  """Sizes of the actor, history and privileged observations; needs no env (e.g. to rebuild saved networks)."""
  return {"actor": ACTOR_SIZE, "history": ACTOR_SIZE * history_length, "privileged": PRIVILEGED_SIZE}


class T1Env:
  """`reset(rng) -> EnvState`, `step(state, action) -> EnvState`, `auto_reset(state) -> EnvState`."""

  def __init__(self, env_cfg, reward_cfg, perturb_cfg, evaluation: bool = False):
    """Builds the model and resolves names once.

    Args:
      env_cfg, reward_cfg, perturb_cfg: the `env`, `reward` and `perturb` config sections.
      evaluation: no domain randomization, pushes or resampling of commands and forces; the protocols set
        command, preference and force with `set_conditions`.
    """
    _check(env_cfg, reward_cfg, perturb_cfg)
    # Own copies: a caller editing its ConfigDict later must not change this env's Python-side behaviour.
    env_cfg, reward_cfg, perturb_cfg = copy.deepcopy((env_cfg, reward_cfg, perturb_cfg))
    self.cfg, self.reward_cfg, self.perturb_cfg, self.evaluation = env_cfg, reward_cfg, perturb_cfg, evaluation
    self.mj_model = robot.load_model(env_cfg.terrain)
    opt = self.mj_model.opt
    opt.timestep = env_cfg.sim_dt
    opt.iterations, opt.ls_iterations = env_cfg.solver_iterations, env_cfg.ls_iterations
    self.mjx_model = mjx.put_model(self.mj_model, impl="jax")
    self.dt = env_cfg.ctrl_dt
    self.n_substeps = int(round(env_cfg.ctrl_dt / env_cfg.sim_dt))
    self.episode_steps = int(round(env_cfg.episode_length_s / env_cfg.ctrl_dt))
    self._stand_delay_steps = int(round(reward_cfg.stand_delay_s / env_cfg.ctrl_dt))
    self._stand_after_push_steps = int(round(reward_cfg.stand_after_push_s / env_cfg.ctrl_dt))
    self.default_gait_frequency = 0.5 * float(sum(env_cfg.gait_frequency))  # Hz, what `set_conditions` walks at
    self.scales = rewards.active_scales(reward_cfg.scales)
    m = self.mj_model
    self._qpos_idx = jnp.asarray(robot.joint_qpos_indices(m, env_cfg.joint_names))
    self._qvel_idx = self._qpos_idx - 1  # freejoint: 7 qpos, 6 qvel
    key = m.key("home")
    self._init_qpos = jnp.asarray(key.qpos)
    self.default_pose = jnp.asarray(key.qpos[np.asarray(self._qpos_idx)])
    self.joint_range = jnp.asarray(m.jnt_range[1:])
    self.torque_limit = jnp.asarray(m.actuator_ctrlrange[:, 1])
    self._trunk = m.body(robot.TRUNK).id
    self._feet = jnp.array([m.body(b).id for b in robot.FEET])
    self._foot_spheres = jnp.array([[m.geom(g).id for g in side] for side in robot.FOOT_SPHERES])
    self._ground = [m.geom(robot.FLOOR).id] + ([m.geom(robot.FLAT_FLOOR).id] if env_cfg.terrain == "curriculum" else [])
    self._ground_z = jnp.asarray(m.geom_pos[self._ground, 2])
    self._nominal_mass = jnp.asarray(m.body_mass)
    self._nominal_ipos = jnp.asarray(m.body_ipos)
    self._heightfield = _heightfield(m) if env_cfg.terrain != "flat" else None
    self._nominal = perturbations.Nominal(
        kp=jnp.asarray(env_cfg.kp, jnp.float32), kd=jnp.asarray(env_cfg.kd, jnp.float32), nbody=m.nbody)
    self.history_length = env_cfg.history_length
    self.action_size = len(env_cfg.joint_names)
    self.num_objectives = len(rewards.OBJECTIVES)

  @property
  def observation_size(self) -> dict:
    return observation_sizes(self.history_length)

  # ---------------------------------------------------------------------------------------------- reset
  def reset(self, rng: jax.Array, curriculum: jax.Array | float = 0.0) -> EnvState:
    """A new episode: robot near the home pose, fresh command, preference, force and domain samples."""
    keys = dict(zip(("next", "pref", "cmd", "wrench", "push", "dom", "q", "xy", "yaw", "v", "obs"),
                    jax.random.split(rng, 11)))
    curriculum = jnp.asarray(curriculum, jnp.float32)
    rough = self._rough(curriculum)
    domain = (perturbations.nominal_domain(self._nominal) if self.evaluation
              else perturbations.sample_domain(keys["dom"], self.perturb_cfg, self._nominal))
    qpos, qvel = self._initial_state(keys, rough)
    data = mjx.make_data(self.mjx_model).replace(qpos=qpos, qvel=qvel)
    data = mjx.forward(self._randomized_model(domain, rough), data)
    command, command_timer, gait_frequency = self._sample_command(keys["cmd"])
    feet_pos = data.xpos[self._feet]
    info = EnvInfo(
        rng=keys["next"], step=jnp.zeros((), jnp.int32), curriculum=curriculum,
        preference=preferences.sample(keys["pref"], self.cfg.mode, self.cfg.fixed_preference,
                                      self.cfg.preference_edge_probability),
        command=command, command_timer=command_timer, gait_frequency=gait_frequency,
        gait_phase=jnp.zeros(()),
        wrench=self._initial_wrench(keys["wrench"], curriculum),
        push_timer=NEVER * jnp.ones((), jnp.int32) if self.evaluation
        else perturbations.push_steps(keys["push"], self.perturb_cfg, self.dt),
        domain=domain, last_action=jnp.zeros(self.action_size), last_target=self.default_pose,
        last_joint_vel=jnp.zeros(self.action_size), last_root_vel=qvel[:6], last_feet_pos=feet_pos,
        filtered_velocity=jnp.zeros(3), history=jnp.zeros((self.history_length, ACTOR_SIZE)), rough=rough,
        stand_steps=jnp.zeros((), jnp.int32))
    kinematics = self._kinematics(data, info)
    frame = self._actor_frame(kinematics, info, keys["obs"])
    info = info.replace(history=jnp.tile(frame, (self.history_length, 1)))
    zero = jnp.zeros(())
    metrics = {k: zero for k in self._metric_names()}
    return EnvState(data=data, obs=self._obs(kinematics, info, frame), reward=jnp.zeros(self.num_objectives),
                    done=zero, truncation=zero, velocity=kinematics["velocity"], torque=jnp.zeros(self.action_size),
                    metrics=metrics, info=info)

  def _initial_state(self, keys, rough):
    qpos = self._init_qpos
    joint_noise = self.cfg.reset_joint_noise * jax.random.normal(keys["q"], (self.action_size,))
    qpos = qpos.at[self._qpos_idx].add(joint_noise)
    if not self.evaluation:
      qpos = qpos.at[0:2].add(jax.random.uniform(keys["xy"], (2,), minval=-1.0, maxval=1.0) * self.cfg.reset_xy)
      yaw = jax.random.uniform(keys["yaw"], (), maxval=2 * jnp.pi)
      qpos = qpos.at[3:7].set(jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
    # The rough ground spans +-3 cm around z = 0: start above it and drop onto it.
    qpos = qpos.at[2].add(jnp.where(rough, 0.03, 0.0))
    qvel = jnp.zeros(self.mj_model.nv)
    if not self.evaluation:
      qvel = qvel.at[0:2].set(self.cfg.reset_lin_vel * jax.random.normal(keys["v"], (2,)))
    return qpos, qvel

  def _initial_wrench(self, rng, curriculum):
    if self.evaluation:
      return perturbations.Wrench(force=jnp.zeros(3), torque=jnp.zeros(3), timer=NEVER * jnp.ones((), jnp.int32))
    return perturbations.sample_wrench(rng, self.perturb_cfg, curriculum, self.dt)

  def _sample_command(self, rng):
    keys = jax.random.split(rng, 5)
    c = self.cfg
    bounds = jnp.array([c.command_lin_vel_x, c.command_lin_vel_y, c.command_yaw_rate])
    command = jax.random.uniform(keys[0], (3,), minval=bounds[:, 0], maxval=bounds[:, 1])
    still = jax.random.uniform(keys[1]) < c.still_probability
    frequency = jax.random.uniform(keys[2], (), minval=c.gait_frequency[0], maxval=c.gait_frequency[1])
    lo, hi = (round(s / self.dt) for s in c.command_resample_s)
    timer = NEVER * jnp.ones((), jnp.int32) if self.evaluation else jax.random.randint(keys[3], (), lo, hi + 1)
    return jnp.where(still, 0.0, command), timer, jnp.where(still & c.stand_when_still, 0.0, frequency)

  # ----------------------------------------------------------------------------------------------- step
  def step(self, state: EnvState, action: jax.Array) -> EnvState:
    """One policy step (n_substeps physics steps). Never resets: see `auto_reset`."""
    info = state.info
    keys = dict(zip(("next", "wrench", "push", "cmd", "obs"), jax.random.split(info.rng, 5)))
    action = jnp.clip(action, -self.cfg.action_clip, self.cfg.action_clip)
    target = self.default_pose + self.cfg.action_scale * action
    model = self._randomized_model(info.domain, info.rough)
    data = self._apply_push(state.data, info, keys["push"])
    data, torque = self._physics(model, data, info, target)

    nan = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
    data = jax.tree.map(lambda x: jnp.nan_to_num(x) if jnp.issubdtype(x.dtype, jnp.floating) else x, data)
    info = self._advance(info, keys)
    kinematics = self._kinematics(data, info)
    reward, terms, stand_steps = self._rewards(kinematics, info, torque, target, state.info)
    info = info.replace(
        last_action=action, last_target=target, last_joint_vel=kinematics["joint_vel"],
        last_root_vel=kinematics["root_vel"], last_feet_pos=kinematics["feet_pos"],
        filtered_velocity=kinematics["filtered_velocity"], stand_steps=stand_steps)

    frame = self._actor_frame(kinematics, info, keys["obs"])
    info = info.replace(history=jnp.concatenate([info.history[1:], frame[None]], axis=0))
    fallen = (kinematics["height"] < self.cfg.terminate_height) | nan
    out_of_bounds = jnp.any(jnp.abs(data.qpos[0:2]) > 9.0) & info.rough
    truncation = ((info.step >= self.episode_steps) | out_of_bounds) & ~fallen
    done = fallen | truncation
    reward = jnp.where(nan, 0.0, reward)
    metrics = {
        **{f"reward/{k}": v for k, v in terms.items()},
        **{f"objective/{k}": reward[i] for i, k in enumerate(rewards.OBJECTIVES)},
        "env/fall": (fallen & ~nan).astype(jnp.float32), "env/nan": nan.astype(jnp.float32),
        "env/episode_length": info.step.astype(jnp.float32),
        "env/force": jnp.linalg.norm(info.wrench.force), "env/push_level": perturbations.interpolate(
            self.perturb_cfg.push_velocity, info.curriculum),
    }
    return EnvState(data=data, obs=self._obs(kinematics, info, frame), reward=reward,
                    done=done.astype(jnp.float32), truncation=truncation.astype(jnp.float32),
                    velocity=kinematics["velocity"], torque=torque, metrics=metrics, info=info)

  def auto_reset(self, state: EnvState) -> EnvState:
    """Replaces finished episodes by fresh ones (same curriculum level); keeps reward, done and metrics."""
    key_reset, key_next = jax.random.split(state.info.rng)
    fresh = self.reset(key_reset, state.info.curriculum)
    fresh = fresh.replace(reward=state.reward, done=state.done, truncation=state.truncation, metrics=state.metrics)
    state = state.replace(info=state.info.replace(rng=key_next))
    return jax.tree.map(lambda a, b: jnp.where(state.done > 0, a, b), fresh, state)

  # ------------------------------------------------------------------------------------ pure setters
  def set_curriculum(self, state: EnvState, level: jax.Array) -> EnvState:
    """Writes the global curriculum level; the terrain follows at the next reset."""
    return state.replace(info=state.info.replace(curriculum=jnp.asarray(level, jnp.float32)))

  def set_conditions(self, state: EnvState, preference=None, command=None, force=None, torque_z=None,
                     gait_frequency=None) -> EnvState:
    """Fixes preference, command (v_x, v_y, w_z), force (world F_x, F_y) and yaw torque of an episode.

    Any argument left None keeps its value. Fixed values are held (timers stop) until set again. A command walks
    at `gait_frequency` (default: the middle of the range); a zero command stands (frequency 0) unless
    `env.stand_when_still` is False.
    """
    info = state.info
    if preference is not None:
      info = info.replace(preference=jnp.asarray(preference, jnp.float32))
    if command is not None:
      command = jnp.asarray(command, jnp.float32)
      walking = jnp.any(command != 0) | (not self.cfg.stand_when_still)
      walk_f = self.default_gait_frequency if gait_frequency is None else gait_frequency
      # float32, not weak-typed: a weak-typed leaf makes a jitted step compile again for the state
      frequency = jnp.where(walking, walk_f, 0.0).astype(jnp.float32)
      info = info.replace(command=command, command_timer=NEVER + 0 * info.command_timer, gait_frequency=frequency)
    wrench = info.wrench
    if force is not None:
      wrench = wrench.replace(force=jnp.concatenate([jnp.asarray(force, jnp.float32), jnp.zeros(1)]))
    if torque_z is not None:
      wrench = wrench.replace(torque=jnp.zeros(3).at[2].set(torque_z))
    if force is not None or torque_z is not None:
      wrench = wrench.replace(timer=NEVER + 0 * wrench.timer)
    info = info.replace(wrench=wrench)
    # The preference and command entries of the frames already observed change with the conditions.
    fixed = jnp.concatenate([info.preference, info.command])
    history = info.history.at[:, :6].set(fixed)
    info = info.replace(history=history)
    return state.replace(info=info, obs=self._obs(self._kinematics(state.data, info), info, history[-1]))

  # ---------------------------------------------------------------------------------------- internals
  def _rough(self, curriculum):
    if self.cfg.terrain == "curriculum":
      return perturbations.is_rough(curriculum, self.perturb_cfg.terrain_switch)
    return jnp.asarray(self.cfg.terrain == "rough")

  def _randomized_model(self, domain: perturbations.DomainParams, rough) -> mjx.Model:
    m = self.mjx_model
    ground = jnp.asarray(self._ground)
    geom_friction = m.geom_friction.at[ground, 0].set(domain.friction)
    body_mass = (self._nominal_mass * domain.link_mass_scale).at[self._trunk].set(
        self._nominal_mass[self._trunk] * domain.trunk_mass_scale)
    body_ipos = self._nominal_ipos.at[self._trunk].add(domain.trunk_com_offset)
    replaced = dict(geom_friction=geom_friction, body_mass=body_mass, body_ipos=body_ipos)
    if self.cfg.terrain == "curriculum":  # [heightfield, plane]: lower the one not in use out of reach
      z = jnp.where(rough, jnp.array([0.0, -robot.HIDDEN_DEPTH]), jnp.array([-robot.HIDDEN_DEPTH, 0.0]))
      replaced["geom_pos"] = m.geom_pos.at[ground, 2].set(z + jnp.array([self._ground_z[0], 0.0]) * rough)
    return m.replace(**replaced)

  def _apply_push(self, data, info, rng):
    if self.evaluation:
      return data
    push = self._pushed(info).astype(jnp.float32)
    still = jnp.all(info.command == 0)
    kick = perturbations.push_velocity(rng, self.perturb_cfg, info.curriculum, still) * push
    return data.replace(qvel=data.qvel.at[0:3].add(kick))

  def _world_force(self, yaw, info) -> jax.Array:
    """[3] the held pull in the world frame, for a trunk heading `yaw` (evaluation's pulls are in the world frame)."""
    follows = self.perturb_cfg.force_follows_heading and not self.evaluation
    return perturbations.world_force(info.wrench.force, yaw, follows)

  @staticmethod
  def _pushed(info) -> jax.Array:
    """() bool: this step kicks the trunk (never in evaluation, whose push timer does not run out)."""
    return info.push_timer <= 1

  def _physics(self, model, data, info, target):
    """n_substeps of PD control + MJX physics, the external wrench held on the trunk's CoM."""
    domain = info.domain
    force = self._world_force(_yaw(data.xmat[self._trunk]), info)
    xfrc = jnp.zeros((self.mj_model.nbody, 6)).at[self._trunk].set(jnp.concatenate([force, info.wrench.torque]))
    data = data.replace(xfrc_applied=xfrc)

    def substep(carry, i):
      data, torque_sum = carry
      q_target = jnp.where(i >= domain.action_delay, target, info.last_target)
      q, qd = data.qpos[self._qpos_idx], data.qvel[self._qvel_idx]
      tau = domain.kp * (q_target - q) - domain.kd * qd
      tau = tau - jnp.minimum(domain.joint_friction, jnp.abs(tau)) * jnp.sign(tau)  # Booster Gym's joint friction
      tau = jnp.clip(tau, -self.torque_limit, self.torque_limit)
      data = mjx.step(model, data.replace(ctrl=tau))
      return (data, torque_sum + tau), None

    (data, torque_sum), _ = jax.lax.scan(substep, (data, jnp.zeros(self.action_size)), jnp.arange(self.n_substeps))
    return data, torque_sum / self.n_substeps

  def _advance(self, info, keys):
    """Clocks: step counter, gait phase, command, force and push timers (resampling where they run out)."""
    command, command_timer, frequency = self._sample_command(keys["cmd"])
    resample = info.command_timer <= 1
    push_timer = jnp.where(info.push_timer <= 1, perturbations.push_steps(keys["push"], self.perturb_cfg, self.dt),
                           info.push_timer - 1)
    frequency = jnp.where(resample, frequency, info.gait_frequency)
    return info.replace(
        rng=keys["next"], step=info.step + 1,
        command=jnp.where(resample, command, info.command),
        command_timer=jnp.where(resample, command_timer, info.command_timer - 1),
        gait_frequency=frequency,
        gait_phase=jnp.mod(info.gait_phase + self.dt * frequency, 1.0),
        wrench=perturbations.step_wrench(keys["wrench"], info.wrench, self.perturb_cfg, info.curriculum, self.dt),
        push_timer=push_timer)

  def _kinematics(self, data, info) -> dict:
    """Trunk and feet quantities in the heading frame, shared by rewards and observations."""
    rot = data.xmat[self._trunk]
    yaw = _yaw(rot)
    heading = _rot_z(-yaw)
    lin_world = data.qvel[0:3]
    ang_body = data.qvel[3:6]
    lin_heading = heading @ lin_world
    yaw_rate = (rot @ ang_body)[2]
    velocity = jnp.concatenate([lin_heading[:2], yaw_rate[None]])
    w = self.reward_cfg.velocity_filter
    feet_pos = data.xpos[self._feet]
    feet_rot = data.xmat[self._feet]
    feet_rel = heading @ (feet_pos[0] - feet_pos[1])
    return dict(
        rot=rot, yaw=yaw, heading=heading, gravity=rot.T @ jnp.array([0.0, 0.0, -1.0]), ang_body=ang_body,
        lin_body=rot.T @ lin_world, lin_world=lin_world, velocity=velocity,
        filtered_velocity=w * velocity + (1 - w) * info.filtered_velocity,
        joint_pos=data.qpos[self._qpos_idx], joint_vel=data.qvel[self._qvel_idx],
        root_vel=data.qvel[0:6], feet_pos=feet_pos,
        feet_yaw=jnp.arctan2(feet_rot[:, 1, 0], feet_rot[:, 0, 0]),
        feet_roll=jnp.arctan2(feet_rot[:, 2, 1], feet_rot[:, 2, 2]),
        feet_lateral_distance=feet_rel[1], force_heading=heading @ self._world_force(yaw, info),
        feet_contact=self.feet_contact(data),
        height=data.qpos[2] - self._terrain_height(data.qpos[0:2], info.rough),
    )

  def feet_contact(self, data) -> jax.Array:
    """[2] 1.0 where any sphere of the foot touches the ground (robot.FOOT_CONTACT_DISTANCE)."""
    contact = data._impl.contact  # pylint: disable=protected-access
    close = contact.dist < robot.FOOT_CONTACT_DISTANCE
    geoms = contact.geom
    touching = jax.vmap(lambda spheres: jnp.any(close & jnp.any(jnp.isin(geoms, spheres), axis=-1)))(
        self._foot_spheres)
    return touching.astype(jnp.float32)

  def _terrain_height(self, xy, rough):
    if self._heightfield is None:
      return jnp.zeros(())
    grid, half, elevation, offset = self._heightfield
    n = grid.shape[0]
    idx = jnp.clip(jnp.round((xy + half) / (2 * half) * (n - 1)).astype(jnp.int32), 0, n - 1)
    return jnp.where(rough, grid[idx[1], idx[0]] * elevation + offset, 0.0)

  def _rewards(self, k, info, torque, target, previous: EnvInfo):
    """[3] objectives (r_c, r_f, r_r), the regularization terms, and the new `EnvInfo.stand_steps`."""
    w = info.wrench
    v_ext = rewards.force_equivalent_velocity(
        k["force_heading"], w.torque[2], self.perturb_cfg.force_to_velocity, self.perturb_cfg.torque_to_yaw_rate)
    stand_steps = jnp.where(rewards.stand_cue(info.command, v_ext, self.reward_cfg.stand_below) > 0,
                            previous.stand_steps + 1, 0)
    # A push holds the count where standing resumes stand_after_push_s later, so the robot may step to recover
    # unpaid by feet_stance; with 0 the step's `stand` is as without the push.
    stand_steps = jnp.where(self._pushed(previous),
                            jnp.minimum(stand_steps, self._stand_delay_steps + 1 - self._stand_after_push_steps),
                            stand_steps)
    sigma, yaw_w = self.reward_cfg.tracking_sigma, self.reward_cfg.yaw_tracking_weight
    yaw_sigma = self.reward_cfg.yaw_tracking_sigma or sigma
    r_c = rewards.velocity_kernel(k["filtered_velocity"], info.command, sigma, yaw_w, yaw_sigma)
    r_f = rewards.velocity_kernel(k["filtered_velocity"], v_ext, sigma, yaw_w, yaw_sigma)
    inputs = dict(
        height=k["height"], height_target=self.reward_cfg.base_height_target, gravity=k["gravity"], torque=torque,
        torque_limit=self.torque_limit, joint_vel=k["joint_vel"], joint_pos=k["joint_pos"],
        joint_range=self.joint_range, base_lin_vel=k["lin_world"], base_ang_vel=k["ang_body"],
        last_joint_vel=previous.last_joint_vel, root_vel=k["root_vel"], last_root_vel=previous.last_root_vel,
        dt=self.dt, target_delta=target - previous.last_target,
        feet_vel=(k["feet_pos"] - previous.last_feet_pos) / self.dt, feet_contact=k["feet_contact"],
        feet_yaw=k["feet_yaw"], base_yaw=k["yaw"], feet_roll=k["feet_roll"],
        feet_lateral_distance=k["feet_lateral_distance"], feet_distance_ref=self.reward_cfg.feet_distance_ref,
        gait_phase=info.gait_phase, swing_window=self.reward_cfg.swing_period, gait_frequency=info.gait_frequency,
        # To stand once the cue holds now and held for the delay's steps before this one.
        stand=(stand_steps > self._stand_delay_steps).astype(jnp.float32),
        # The compliant end, which a pull must find ready to step, is paid more to stand when nothing pulls.
        stance_weight=1.0 + self.reward_cfg.stance_gain_per_w_f * info.preference[1])
    start, end = self.reward_cfg.penalty_curriculum
    # Full penalties in evaluation, whatever curriculum level the protocol's reset passes.
    scale = 1.0 if self.evaluation else rewards.penalty_scale(info.curriculum, start, end)
    r_r, terms = rewards.regularization(inputs, self.scales, scale)
    return jnp.stack([r_c, r_f, r_r]), terms, stand_steps

  def _actor_frame(self, k: dict, info, rng) -> jax.Array:
    """The 51 deployable values of Table I from the step's kinematics, with Gaussian sensor noise."""
    parts = dict(
        gravity=(k["gravity"], self.cfg.noise_gravity),
        angular_velocity=(k["ang_body"], self.cfg.noise_gyro),
        joint_pos=(k["joint_pos"] - self.default_pose, self.cfg.noise_joint_pos),
        joint_vel=(k["joint_vel"], self.cfg.noise_joint_vel))
    keys = dict(zip(parts, jax.random.split(rng, len(parts))))
    parts = {name: x + std * jax.random.normal(keys[name], x.shape) for name, (x, std) in parts.items()}
    angle = 2 * jnp.pi * info.gait_phase
    walking = info.gait_frequency > 0
    values = dict(
        preference=info.preference, command=info.command,
        gait_signal=jnp.array([jnp.cos(angle), jnp.sin(angle)]) * walking,
        gait_frequency=info.gait_frequency[None], last_action=info.last_action, **parts)
    return jnp.concatenate([values[name] for name, _ in ACTOR_FRAME])

  def _obs(self, k: dict, info, frame) -> dict:
    """The observation dict from the step's kinematics (see `_kinematics`) and the new actor frame."""
    domain = info.domain
    mass_offset = self._nominal_mass[self._trunk] * (domain.trunk_mass_scale - 1.0)
    privileged = jnp.concatenate([
        domain.trunk_com_offset, mass_offset[None], k["lin_body"], k["height"][None],
        k["force_heading"], info.wrench.torque])
    return {"actor": frame, "history": info.history.reshape(-1), "privileged": privileged}

  def _metric_names(self):
    return ([f"reward/{k}" for k in self.scales] + [f"objective/{k}" for k in rewards.OBJECTIVES]
            + ["env/fall", "env/nan", "env/episode_length", "env/force", "env/push_level"])


def _yaw(rot):
  """() rad: the heading of a body of rotation matrix `rot` [3, 3] (world frame)."""
  return jnp.arctan2(rot[1, 0], rot[0, 0])


def _rot_z(angle):
  c, s = jnp.cos(angle), jnp.sin(angle)
  return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _heightfield(m: mujoco.MjModel):
  """(grid [nrow, ncol] in [0, 1], half-width, elevation, z offset) of the scene's heightfield."""
  nrow, ncol = m.hfield_nrow[0], m.hfield_ncol[0]
  grid = jnp.asarray(m.hfield_data[: nrow * ncol].reshape(nrow, ncol))
  half_x, _, elevation, _ = m.hfield_size[0]
  offset = m.geom_pos[m.geom(robot.FLOOR).id, 2]
  return grid, float(half_x), float(elevation), float(offset)


def _check(env_cfg, reward_cfg, perturb_cfg):
  preferences.check_mode(env_cfg.mode, env_cfg.fixed_preference, env_cfg.preference_edge_probability)
  if reward_cfg.tracking_sigma <= 0:
    raise ValueError(f"reward.tracking_sigma must be > 0, got {reward_cfg.tracking_sigma}")
  if reward_cfg.yaw_tracking_sigma < 0:
    raise ValueError(f"reward.yaw_tracking_sigma must be >= 0 (0: tracking_sigma's width), got "
                     f"{reward_cfg.yaw_tracking_sigma}")
  start, end = reward_cfg.penalty_curriculum
  if not 0 <= start <= 1 or not 0 <= end <= 1:
    raise ValueError(f"reward.penalty_curriculum (start scale, end level) must both be in [0, 1], got "
                     f"{tuple(reward_cfg.penalty_curriculum)}")
  if reward_cfg.stand_below < 0:
    raise ValueError(f"reward.stand_below must be >= 0 m/s (0: no stand cue), got {reward_cfg.stand_below}")
  if reward_cfg.stand_delay_s < 0:
    raise ValueError(f"reward.stand_delay_s must be >= 0 s (0: stand as soon as the cue holds), got "
                     f"{reward_cfg.stand_delay_s}")
  if reward_cfg.stance_gain_per_w_f < 0:
    raise ValueError(f"reward.stance_gain_per_w_f must be >= 0 (0: feet_stance pays the same at every preference), "
                     f"got {reward_cfg.stance_gain_per_w_f}")
  if reward_cfg.stand_after_push_s < 0:
    raise ValueError(f"reward.stand_after_push_s must be >= 0 s (0: a push does not stop standing), got "
                     f"{reward_cfg.stand_after_push_s}")
  if not 0 < reward_cfg.velocity_filter <= 1:
    raise ValueError(f"reward.velocity_filter must be in (0, 1], got {reward_cfg.velocity_filter}")
  ratio = env_cfg.ctrl_dt / env_cfg.sim_dt
  if env_cfg.sim_dt <= 0 or abs(ratio - round(ratio)) > 1e-6:
    raise ValueError(f"env.ctrl_dt ({env_cfg.ctrl_dt}) must be a positive multiple of env.sim_dt ({env_cfg.sim_dt})")
  n_substeps = int(round(ratio))
  low, high = perturb_cfg.action_delay_substeps
  if not 0 <= low <= high < n_substeps:
    # The delay counts physics substeps, so a new sim_dt changes its meaning: say what range fits.
    raise ValueError(f"perturb.action_delay_substeps {tuple(perturb_cfg.action_delay_substeps)} must satisfy "
                     f"0 <= low <= high < {n_substeps} (the substeps of one policy step at env.sim_dt = "
                     f"{env_cfg.sim_dt} s); e.g. (0, {n_substeps - 1}) for 0 - "
                     f"{(n_substeps - 1) * env_cfg.sim_dt * 1e3:.0f} ms")
  if env_cfg.solver_iterations < 1 or env_cfg.ls_iterations < 1:
    raise ValueError(f"env.solver_iterations and env.ls_iterations must be >= 1, got "
                     f"{env_cfg.solver_iterations} and {env_cfg.ls_iterations}")
  if env_cfg.history_length < 1:
    raise ValueError(f"env.history_length must be >= 1, got {env_cfg.history_length}")
  n = len(env_cfg.joint_names)
  if len(env_cfg.kp) != n or len(env_cfg.kd) != n:
    raise ValueError(f"env.kp and env.kd need one gain per joint ({n}); got {len(env_cfg.kp)} and {len(env_cfg.kd)}")
  if perturb_cfg.force_curriculum_end <= 0:
    raise ValueError("perturb.force_curriculum_end must be > 0")
  if perturb_cfg.still_push_scale < 0:
    raise ValueError(f"perturb.still_push_scale must be >= 0 (1: pushes at zero command as strong as while walking), "
                     f"got {perturb_cfg.still_push_scale}")
  if not 0 <= perturb_cfg.force_warmup <= 1:
    raise ValueError(f"perturb.force_warmup must be in [0, 1] (0: off), got {perturb_cfg.force_warmup}")

