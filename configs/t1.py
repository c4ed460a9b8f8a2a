"""MORL: the paper's recipe (preference-conditioned PPO with privileged reconstruction) on the T1.

Every field is overridable from the command line: `--config.ppo.learning_rate=3e-4`, `--config.num_envs=8192`.
"""
import ml_collections

LEG_JOINTS = (
    "Left_Hip_Pitch", "Left_Hip_Roll", "Left_Hip_Yaw", "Left_Knee_Pitch", "Left_Ankle_Pitch", "Left_Ankle_Roll",
    "Right_Hip_Pitch", "Right_Hip_Roll", "Right_Hip_Yaw", "Right_Knee_Pitch", "Right_Ankle_Pitch", "Right_Ankle_Roll",
)


def get_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.seed = 0
  c.num_envs = 8192  # MJX is latency-bound: a large batch costs little more per step than a small one
  # The schedule: the curriculum level is env_steps / num_timesteps. The run stops earlier, at
  # run.stop_at_env_steps, as stage 1 of the shipped MORL policy did (docs/RESULTS.md).
  c.num_timesteps = 300_000_000

  c.env = ml_collections.ConfigDict(dict(
      mode="morl",  # morl | fixed | baseline | sorl (see mjx_morl/preferences.py)
      fixed_preference=(1.0, 1.0, 1.0),  # used by mode=fixed: (w_c, w_f, w_r)
      # mode=morl: w_c at 0 or 2 and w_r at 1, each with this probability (the evaluated settings lie there, on
      # the edges of the paper's distribution). 0: the paper's distribution.
      preference_edge_probability=0.0,
      # flat | rough | curriculum (the paper: flat, then rough from perturb.terrain_switch on; the scene then
      # holds both grounds, and the heightfield collision costs every step)
      terrain="flat",
      joint_names=LEG_JOINTS,
      sim_dt=0.002,
      ctrl_dt=0.02,
      # Newton solver iterations and line-search iterations per physics step, the main cost knob of MJX-JAX:
      # 1 / 4 runs the env step ~1.5x faster than the robot file's 3 / 5, and a policy trained with 1 / 4 walks
      # the same in MuJoCo C with 3 / 5 (see docs/RESULTS.md).
      solver_iterations=1,
      ls_iterations=4,
      episode_length_s=20.0,
      history_length=10,  # actor frames stacked for the encoder (0.2 s)
      action_scale=0.25,  # joint target = default pose + action_scale * action
      action_clip=4.0,  # |action| bound, i.e. 1 rad around the default pose
      kp=(200.0, 200.0, 200.0, 200.0, 50.0, 50.0) * 2,  # Booster Gym's gains
      kd=(5.0, 5.0, 5.0, 5.0, 1.0, 1.0) * 2,
      # Gaussian sensor noise (std), Booster Gym's levels.
      noise_gravity=0.01, noise_gyro=0.1, noise_joint_pos=0.01, noise_joint_vel=0.1,
      command_lin_vel_x=(-1.0, 1.0), command_lin_vel_y=(-0.6, 0.6), command_yaw_rate=(-1.0, 1.0),
      command_resample_s=(8.0, 12.0),
      still_probability=0.1,  # fraction of commands that are zero
      # False: the gait clock runs at every command, so at zero command the robot steps in place and a pull
      # leads it. True: a zero command stops the clock (frequency 0) and the robot stands, as in Booster Gym;
      # standing stiffly, it neither follows a pull nor steps to recover from a push (docs/RESULTS.md).
      stand_when_still=False,
      gait_frequency=(1.0, 2.0),  # Hz
      terminate_height=0.45,  # m, trunk height above the ground
      reset_joint_noise=0.05, reset_xy=1.0, reset_lin_vel=0.1,
  ))

  c.reward = ml_collections.ConfigDict(dict(
      # Clip the scalar PPO reward dt * w . r at 0 (Booster Gym's only_positive_rewards): falling then never pays.
      # Needs the scalar critic (a clipped sum is no sum of per-objective values).
      only_positive=True,
      # Leave that clip off at steps under a zero command, where the robustness test pushes: unclipped everywhere,
      # stage 3 survived 80 N pushes far more often but tracked +0.22 m/s against 20 N (docs/RESULTS.md,
      # seventy-fourth and seventy-seventh sessions). Needs only_positive=True.
      signed_when_still=False,
      # The penalties of r_r (negative scales) are scaled by `start` at curriculum 0, growing to full at `end`
      # (a curriculum level). While the robot still falls, the full penalties (~-6 per step) make 98 % of the
      # scalar rewards negative, so only_positive zeroes nearly all of them and nothing is learnt (see
      # docs/RESULTS.md). (1.0, 0.0): full penalties throughout.
      penalty_curriculum=(0.1, 0.25),
      tracking_sigma=0.25,
      velocity_filter=0.1,  # EMA weight of the newest base velocity in the tracking terms
      yaw_tracking_weight=0.5,  # yaw term relative to the planar one inside r_c and r_f
      # (rad/s)²: the yaw term's own kernel width, so a slow turn can cost more than tracking_sigma would make it.
      # 0: tracking_sigma's.
      yaw_tracking_sigma=0.0,
      base_height_target=0.66,
      feet_distance_ref=0.2,
      swing_period=0.2,
      # m/s: with a zero command and a force-equivalent velocity |k F| below this, the robot is to stand (feet_swing
      # pays nothing, a feet_stance scale pays for both feet down) though its gait clock runs. 0: never.
      stand_below=0.0,
      # s: the robot is to stand only once the cue has held this long, so that from the step a command drops to zero
      # a walker is not paid for having its feet down sooner (docs/RESULTS.md, sixty-second session). 0: at once.
      stand_delay_s=0.0,
      # s: after a push the robot is to stand again only this much later, free to step to recover. 0: at once.
      stand_after_push_s=0.0,
      # feet_stance pays (1 + this * w_f) times its scale: the compliant end, trained to step with a pull, is paid
      # more to stand when nothing pulls. 0: the same at every preference.
      stance_gain_per_w_f=0.0,
      # Regularization terms summed into r_r (Booster Gym's scales; the PPO reward is ctrl_dt * w . r).
      scales=ml_collections.ConfigDict(dict(
          survival=0.25, base_height=-20.0, orientation=-5.0, torques=-2e-4, torque_tiredness=-1e-2,
          power=-2e-3, lin_vel_z=-2.0, ang_vel_xy=-0.2, dof_vel=-1e-4, dof_acc=-1e-7, root_acc=-1e-4,
          action_rate=-1.0, dof_pos_limits=-1.0, feet_slip=-0.1, feet_yaw_diff=-1.0, feet_yaw_mean=-1.0,
          feet_roll=-0.1, feet_distance=-1.0, feet_swing=3.0,
          feet_stance=0.0,  # the stand cue's reward (see stand_below); 0: off, as the cue is by default
      )),
  ))

  c.perturb = ml_collections.ConfigDict(dict(
      force_to_velocity=0.03,  # k: 10 N -> 0.3 m/s, 33 N -> 1 m/s (the command range)
      torque_to_yaw_rate=0.15,  # k_tau: 3 / 5 / 7 N m -> 0.45 / 0.75 / 1.05 rad/s
      force_range=(50.0, 20.0),  # per-axis U(-F, F) bound at curriculum 0 and 1 (paper: 50 N -> 20 N)
      torque_range=(8.0, 5.0),
      force_interval_s=(3.0, 8.0),  # a force is held this long, then resampled
      # True: in training the held force turns with the trunk's heading, so turning away from a pull does not
      # shrink the part that opposes the command (evaluation's pulls stay in the world frame). False: world frame.
      force_follows_heading=False,
      no_force_probability=0.3,  # intervals with no force at all (learn to stop when released)
      no_torque_probability=0.5,
      force_curriculum_end=0.5,  # curriculum level at which the force range reaches its end value
      # > 0: force and torque bounds grow from 0 until this level (not in the paper, which starts at +-50 N;
      # standing is an actively balanced skill for the T1, see docs/RESULTS.md). 0: off.
      force_warmup=0.1,
      push_interval_s=(4.0, 8.0),
      push_velocity=(0.0, 0.6),  # max velocity impulse (m/s) at curriculum 0 and 1
      # Pushes at zero command (the robustness protocol's condition) are this many times push_velocity, so a
      # robot can learn to recover from stronger ones there than its gait is trained with.
      still_push_scale=1.0,
      terrain_switch=0.5,  # curriculum level from which terrain=curriculum is rough
      friction=(0.3, 1.5),
      trunk_com_offset=0.05,  # m per axis
      trunk_mass_scale=(0.8, 1.2),
      link_mass_scale=(0.98, 1.02),
      gain_scale=(0.95, 1.05),  # kp and kd, per joint
      joint_friction=(0.0, 1.0),  # N m Coulomb friction per joint
      action_delay_substeps=(0, 9),  # 0 - 18 ms latency
  ))

  c.network = ml_collections.ConfigDict(dict(
      encoder_hidden=(256, 128), latent_size=32, decoder_hidden=(128,),
      actor_hidden=(256, 128, 128), critic_hidden=(256, 256, 128),
      activation="elu",
      init_noise_std=0.5,
      vector_critic=False,  # one value head per objective, advantage = w . A (see README)
  ))

  c.ppo = ml_collections.ConfigDict(dict(
      unroll_length=24, num_minibatches=4, num_updates_per_batch=5,
      learning_rate=1e-3, lr_schedule="adaptive_kl", desired_kl=0.01,  # lr_schedule: fixed | adaptive_kl
      value_learning_rate=1e-3,  # critic and decoder: fixed, outside the KL schedule (see mjx_morl/ppo.py)
      discounting=0.99, gae_lambda=0.95, clipping_epsilon=0.2, entropy_cost=0.01, value_loss_coef=1.0,
      max_grad_norm=1.0, reconstruction_coef=1.0, force_reconstruction_coef=1.0,
      # Train steps at the start of a run in which only the critic and decoder learn: a run seeded by
      # run.init_policy starts with a fresh critic, whose advantages are noise until it fits the seeded policy.
      critic_warmup_steps=0,
  ))

  c.run = ml_collections.ConfigDict(dict(
      steps_per_call=1,  # train steps per jitted call
      log_every=1,  # calls between metric lines
      # 0: run the whole schedule (num_timesteps). Else stop at the first train step reaching it, the curriculum
      # still following num_timesteps: ~9 min at the 458 k env steps/s of one H100 (+1.5 min compile).
      stop_at_env_steps=244_800_000,
      checkpoint_every=50,  # calls between checkpoints
      keep_checkpoints=3,
      # False: checkpoints leave out the env states (~4 MB instead of ~180 MB at 8192 envs), e.g. to carry a run
      # to another machine; resuming from one starts fresh episodes at the saved curriculum level.
      checkpoint_env_states=True,
      # An exported policy (.npz of mjx_morl.export) that seeds a new run: its encoder, actor and normalizer, e.g.
      # to fine-tune it under changed rewards (mjx_morl/warm_start.py). "": from scratch. A workdir holding a
      # checkpoint resumes that instead.
      init_policy="",
  ))
  return c
