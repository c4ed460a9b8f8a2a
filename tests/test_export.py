"""export.py and inference.py: the .npz round trip, NumpyPolicy vs the JAX policy, and the errors of bad inputs."""
import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_morl import config as config_lib
from mjx_morl import export, networks, rewards, sim2sim
from mjx_morl.envs import t1
from mjx_morl.inference import HeadingHold, NumpyPolicy

PREFERENCE = (0.5, 1.5, 1.2)
COMMAND = (0.4, -0.2, 0.3)


@pytest.fixture(scope="module")
def nets(smoke_config):
  obs_size = t1.observation_sizes(smoke_config.env.history_length)
  return networks.make_networks(smoke_config.network, obs_size, 12, len(rewards.OBJECTIVES))


@pytest.fixture(scope="module")
def params(nets, smoke_config):
  """Fresh weights and a normalizer moved away from the identity, so that every exported array matters."""
  obs_size = t1.observation_sizes(smoke_config.env.history_length)
  p = networks.init_params(nets, jax.random.PRNGKey(3), obs_size, 12)
  keys = dict(zip(("mean", "std", "bias"), jax.random.split(jax.random.PRNGKey(4), 3)))
  mean = {k: 0.2 * jax.random.normal(jax.random.fold_in(keys["mean"], i), (n,))
          for i, (k, n) in enumerate(obs_size.items())}
  std = {k: jax.random.uniform(jax.random.fold_in(keys["std"], i), (n,), minval=0.5, maxval=2.0)
         for i, (k, n) in enumerate(obs_size.items())}
  actor = jax.tree.map(lambda x: x + 0.1 * jax.random.normal(keys["bias"], x.shape), p.actor)
  return p.replace(normalizer=p.normalizer.replace(mean=mean, std=std), actor=actor)


@pytest.fixture(scope="module")
def exported(params, smoke_config, tmp_path_factory):
  path = tmp_path_factory.mktemp("export") / "policy.npz"
  export.export_policy(smoke_config, params, path)
  return path


@pytest.fixture(scope="module")
def jax_targets(nets, smoke_config):
  """The JAX deploy path: deterministic_action on raw obs, then target = default + action_scale * clip(action)."""
  c = smoke_config.env

  @jax.jit
  def targets(params, obs, default_pose):
    action = networks.deterministic_action(nets, params, obs)
    return default_pose + c.action_scale * jnp.clip(action, -c.action_clip, c.action_clip), action
  return targets


def _random_inputs(rng):
  return dict(joint_pos=rng.normal(size=12), joint_vel=rng.normal(size=12), gyro=rng.normal(size=3),
              gravity=rng.normal(size=3), command=np.asarray(COMMAND), preference=np.asarray(PREFERENCE))


def _reference_frame(inputs, default_pose, phase, frequency, last_action):
  """The actor frame written from the env's slice table, independently of inference.py."""
  s, frame = t1.ACTOR_SLICES, np.zeros(t1.ACTOR_SIZE)
  frame[s["preference"]], frame[s["command"]] = inputs["preference"], inputs["command"]
  frame[s["gravity"]], frame[s["angular_velocity"]] = inputs["gravity"], inputs["gyro"]
  frame[s["gait_signal"]] = [np.cos(2 * np.pi * phase), np.sin(2 * np.pi * phase)]
  frame[s["gait_frequency"]] = frequency
  frame[s["joint_pos"]] = inputs["joint_pos"] - default_pose
  frame[s["joint_vel"]], frame[s["last_action"]] = inputs["joint_vel"], last_action
  return frame


# ---------------------------------------------------------------------------------------------- parity
def test_stand_when_still(exported, params, jax_targets, smoke_config):
  """At zero command the gait clock stops (the frame's gait entries are 0) unless stand_when_still is False."""
  c = smoke_config.env
  frequency = 0.5 * sum(c.gait_frequency)
  rng = np.random.default_rng(1)
  runs = {}
  for stand in (True, False):
    policy = NumpyPolicy.load(exported)
    assert policy.stand_when_still is c.stand_when_still  # the export's value
    policy.stand_when_still = stand
    inputs = dict(_random_inputs(rng), command=np.zeros(3))
    runs[stand] = [policy.act(**inputs) for _ in range(3)]
    phase = 0.0 if stand else 2 * c.ctrl_dt * frequency  # the clock before the third step
    frame = _reference_frame(inputs, policy.default_joint_pos, phase, 0.0 if stand else frequency,
                             np.clip((runs[stand][1] - policy.default_joint_pos) / c.action_scale,
                                     -c.action_clip, c.action_clip))
    if stand:
      frame[t1.ACTOR_SLICES["gait_signal"]] = 0.0
    history = policy._history  # pylint: disable=protected-access
    np.testing.assert_allclose(history[-1], frame, atol=1e-6)
    obs = {"actor": frame, "history": history.reshape(-1), "privileged": np.zeros(t1.PRIVILEGED_SIZE)}
    expected, _ = jax_targets(params, jax.tree.map(jnp.float32, obs), jnp.asarray(policy.default_joint_pos, jnp.float32))
    np.testing.assert_allclose(runs[stand][-1], expected, atol=1e-5, rtol=0)
  assert np.abs(runs[True][-1] - runs[False][-1]).max() > 1e-4  # the gait entries reach the actions


def test_parity_on_random_inputs(exported, params, jax_targets, smoke_config):
  policy = NumpyPolicy.load(exported)
  c = smoke_config.env
  frequency, default_pose = 0.5 * sum(c.gait_frequency), policy.default_joint_pos
  rng = np.random.default_rng(0)
  history, last_action, phase = None, np.zeros(12), 0.0
  for _ in range(2 * c.history_length + 1):  # past the point where the first, repeated frame leaves the history
    inputs = _random_inputs(rng)
    frame = _reference_frame(inputs, default_pose, phase, frequency, last_action)
    history = np.tile(frame, (c.history_length, 1)) if history is None else np.concatenate([history[1:], frame[None]])
    obs = {"actor": frame, "history": history.reshape(-1), "privileged": np.zeros(t1.PRIVILEGED_SIZE)}
    expected, action = jax_targets(params, jax.tree.map(jnp.float32, obs), jnp.asarray(default_pose, jnp.float32))
    np.testing.assert_allclose(policy.act(**inputs), expected, atol=1e-5, rtol=0)
    last_action = np.clip(np.asarray(action), -c.action_clip, c.action_clip)
    phase = np.mod(phase + c.ctrl_dt * frequency, 1.0)
  assert np.ptp(last_action) > 0.1  # the check compared real actions, not a saturated constant


@pytest.fixture(scope="module")
def parity_env(smoke_config):
  """An evaluation env without sensor noise whose reset frame already walks at the default gait frequency.

  T1Env.reset samples a gait frequency and `set_conditions` rewrites only the preference and command entries
  of the frames already observed, so with a frequency range of one value the env's first frames equal those of
  a deploy loop started with a command (NumpyPolicy), and the two can be compared step by step.
  """
  c = smoke_config.copy_and_resolve_references()
  c.env.update(dict(noise_gravity=0.0, noise_gyro=0.0, noise_joint_pos=0.0, noise_joint_vel=0.0,
                    gait_frequency=(1.5, 1.5), still_probability=0.0))
  return t1.T1Env(c.env, c.reward, c.perturb, evaluation=True)


def test_parity_along_env_rollout(parity_env, exported, jax_targets, smoke_config):
  """NumpyPolicy fed the quantities of EnvState.data gives the targets of the JAX policy on the env's obs."""
  env = parity_env
  _, loaded = export.load_params(exported)
  policy = NumpyPolicy.load(exported)
  trunk = env.mj_model.body("Trunk").id
  qpos_idx, qvel_idx = (np.array([env.mj_model.joint(n).qposadr[0] for n in smoke_config.env.joint_names]),
                        np.array([env.mj_model.joint(n).dofadr[0] for n in smoke_config.env.joint_names]))
  step = jax.jit(env.step)
  state = env.set_conditions(jax.jit(env.reset)(jax.random.PRNGKey(0)), preference=PREFERENCE, command=COMMAND)
  preference = np.asarray(PREFERENCE)
  for i in range(12):
    if i == 6:  # an online preference switch, as in the paper's Fig. 5
      preference = np.array([1.8, 0.2, 1.0])
      state = env.set_conditions(state, preference=preference)
    d = jax.device_get(state.data)
    targets = policy.act(
        joint_pos=d.qpos[qpos_idx], joint_vel=d.qvel[qvel_idx], gyro=d.qvel[3:6],
        gravity=d.xmat[trunk].T @ np.array([0.0, 0.0, -1.0]), command=COMMAND, preference=preference)
    expected, action = jax_targets(loaded, state.obs, env.default_pose)
    np.testing.assert_allclose(targets, expected, atol=1e-5, rtol=0, err_msg=f"step {i}")
    state = step(state, action)


def test_load_params_round_trip(exported, params, smoke_config):
  config, loaded = export.load_params(exported)
  assert config_lib.to_json(config) == config_lib.to_json(smoke_config) and config.is_locked
  for name in ("encoder", "actor"):
    jax.tree.map(np.testing.assert_array_equal, getattr(loaded, name), getattr(params, name))
  for key in ("actor", "history"):
    np.testing.assert_array_equal(loaded.normalizer.mean[key], params.normalizer.mean[key])
    np.testing.assert_array_equal(loaded.normalizer.std[key], params.normalizer.std[key])
  # Not exported: present with the stored config's shapes, as zeros.
  assert jax.tree.map(jnp.shape, loaded.critic) == jax.tree.map(jnp.shape, params.critic)
  assert all(float(jnp.abs(x).max()) == 0 for x in jax.tree.leaves(loaded.decoder))


# -------------------------------------------------------------------------------------------- metadata
def test_metadata(exported, params, eval_env, smoke_config):
  with np.load(exported) as npz:
    meta = json.loads(str(npz["metadata"]))
    files = set(npz.files)
  c = smoke_config
  assert not {k for k in files if k.startswith(("critic", "decoder"))}
  assert {"normalizer/actor/mean", "normalizer/history/std", "encoder/hidden_0/kernel", "actor/hidden_1/bias"} <= files
  assert meta["joint_names"] == list(c.env.joint_names)
  np.testing.assert_allclose(meta["kp"], c.env.kp)
  np.testing.assert_allclose(meta["kd"], c.env.kd)
  np.testing.assert_allclose(meta["torque_limit"], eval_env.torque_limit)
  np.testing.assert_allclose(meta["default_joint_pos"], eval_env.default_pose)
  assert (meta["control_dt"], meta["sim_dt"]) == (c.env.ctrl_dt, c.env.sim_dt)
  assert (meta["action_scale"], meta["action_clip"], meta["history_length"]) == (
      c.env.action_scale, c.env.action_clip, c.env.history_length)
  assert meta["gait_frequency"] == pytest.approx(np.mean(c.env.gait_frequency))
  assert meta["stand_when_still"] is c.env.stand_when_still
  np.testing.assert_allclose(meta["exploration_std"], np.exp(params.log_std), rtol=1e-6)  # a warm start's noise
  assert (meta["force_to_velocity"], meta["torque_to_yaw_rate"]) == (
      c.perturb.force_to_velocity, c.perturb.torque_to_yaw_rate)
  assert meta["activation"] == c.network.activation
  latent = c.network.latent_size
  assert meta["layer_sizes"]["encoder"] == [t1.ACTOR_SIZE * c.env.history_length, *c.network.encoder_hidden, latent]
  assert meta["layer_sizes"]["actor"] == [t1.ACTOR_SIZE + latent, *c.network.actor_hidden, 12]
  assert meta["config"] == json.loads(config_lib.to_json(c))
  policy = NumpyPolicy.load(exported)
  assert policy.joint_names == tuple(c.env.joint_names) and policy.control_dt == c.env.ctrl_dt
  assert policy.force_to_velocity == c.perturb.force_to_velocity
  assert policy.kp.shape == policy.kd.shape == policy.torque_limit.shape == policy.default_joint_pos.shape == (12,)


def test_inference_imports_numpy_only():
  code = ("import sys, mjx_morl.inference\n"
          "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxlib', 'flax', 'brax', 'mujoco'))\n"
          "print(heavy)\nsys.exit(1 if heavy else 0)")
  result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
  assert result.returncode == 0, f"mjx_morl.inference imported {result.stdout} {result.stderr}"


# ------------------------------------------------------------------------------------------ bad inputs
@pytest.mark.parametrize("name, value, message", [
    ("joint_pos", np.zeros(11), "joint_pos must have shape"),
    ("joint_vel", np.zeros((12, 1)), "joint_vel must have shape"),
    ("gyro", np.zeros(2), "gyro must have shape"),
    ("gravity", np.zeros(4), "gravity must have shape"),
    ("command", np.zeros(2), "command must have shape"),
    ("preference", np.ones(2), "preference must have shape"),
    ("joint_pos", np.full(12, np.nan), "joint_pos holds non-finite"),
    ("gyro", np.array([0.0, np.inf, 0.0]), "gyro holds non-finite"),
    ("preference", np.array([1.0, 0.5, 1.0]), "off the simplex"),
    ("preference", np.array([2.5, -0.5, 1.0]), "off the simplex"),
    ("preference", np.array([1.0, 1.0, -0.1]), "off the simplex"),
])
def test_bad_act_inputs(exported, name, value, message):
  policy = NumpyPolicy.load(exported)
  inputs = {**_random_inputs(np.random.default_rng(1)), name: value}
  with pytest.raises(ValueError, match=message):
    policy.act(**inputs)


def test_preference_on_the_simplex_within_tolerance(exported):
  policy = NumpyPolicy.load(exported)
  policy.act(**{**_random_inputs(np.random.default_rng(2)), "preference": np.array([2.0, 0.0005, 0.0])})


def test_bad_files(exported, rewrite_export, tmp_path):
  with pytest.raises(FileNotFoundError, match="No exported policy"):
    NumpyPolicy.load(tmp_path / "missing.npz")
  garbage = tmp_path / "garbage.npz"
  garbage.write_bytes(b"PK\x03\x04 not really a zip archive")
  with pytest.raises(ValueError, match="not a readable .npz"):
    NumpyPolicy.load(garbage)
  truncated = tmp_path / "truncated.npz"
  truncated.write_bytes(exported.read_bytes()[:2000])
  with pytest.raises(ValueError, match="not a readable .npz"):
    NumpyPolicy.load(truncated)
  with pytest.raises(ValueError, match="lacks the arrays"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "no_norm.npz", drop=("normalizer/history/std",)))
  with pytest.raises(ValueError, match="no 'metadata'"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "no_meta.npz", drop=("metadata",)))
  with pytest.raises(ValueError, match="format version"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "v0.npz", metadata=lambda m: {**m, "format_version": 0}))
  with pytest.raises(ValueError, match="metadata lacks"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "no_kp.npz",
                                    metadata=lambda m: {k: v for k, v in m.items() if k != "kp"}))
  with pytest.raises(ValueError, match="actor frame"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "frame.npz", metadata=lambda m: {**m, "actor_frame": []}))
  with pytest.raises(ValueError, match="lacks the arrays"):
    export.load_params(rewrite_export(exported, tmp_path / "no_actor.npz", drop=("actor/hidden_0/kernel",)))


def test_arrays_that_do_not_fit_the_metadata_are_refused_at_load(exported, rewrite_export, tmp_path):
  with np.load(exported) as npz:
    kernel, mean, std = npz["actor/hidden_1/kernel"], npz["normalizer/history/mean"], npz["normalizer/actor/std"]
  # Each would otherwise fail only at the first act(), or broadcast silently (a one-element mean).
  cases = {
      "kernel": ({"actor/hidden_1/kernel": kernel[:-1]}, None, "actor/hidden_1/kernel"),
      "mean": ({"normalizer/history/mean": mean[:1]}, None, "normalizer/history/mean"),
      "layers": ({}, lambda m: {**m, "history_length": m["history_length"] + 1}, "encoder"),
      "joints": ({}, lambda m: {**m, "joint_names": m["joint_names"][:-1]}, "actor"),
  }
  for name, (replace, metadata, culprit) in cases.items():
    path = rewrite_export(exported, tmp_path / f"{name}.npz", replace=replace, metadata=metadata)
    with pytest.raises(ValueError, match=f"do not fit its metadata.*{culprit}"):
      NumpyPolicy.load(path)
  with pytest.raises(ValueError, match="layer_sizes must map"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "sizes.npz", metadata=lambda m: {**m, "layer_sizes": {}}))
  with pytest.raises(ValueError, match="normalizer std of \\['actor'\\] is not positive"):
    NumpyPolicy.load(rewrite_export(exported, tmp_path / "flat.npz", replace={"normalizer/actor/std": 0 * std}))


def test_non_finite_params_are_not_exported(params, smoke_config, tmp_path):
  broken = params.replace(actor=jax.tree.map(lambda x: x.at[0].set(jnp.nan), params.actor))
  with pytest.raises(ValueError, match="non-finite"):
    export.export_policy(smoke_config, broken, tmp_path / "nan.npz")
  assert not (tmp_path / "nan.npz").exists()


def test_cli_exports_what_restore_policy_returns(params, smoke_config, tmp_path, monkeypatch):
  import mjx_morl  # pylint: disable=import-outside-toplevel
  calls = []

  def restore_policy(workdir, step=None):
    calls.append((workdir, step))
    return smoke_config, params
  fake = type(sys)("mjx_morl.checkpoint")
  fake.restore_policy = restore_policy
  fake.CheckpointError = type("CheckpointError", (RuntimeError,), {})
  monkeypatch.setitem(sys.modules, "mjx_morl.checkpoint", fake)
  monkeypatch.setattr(mjx_morl, "checkpoint", fake, raising=False)
  out = tmp_path / "cli_policy"  # no .npz suffix: written as given
  export.main([f"--workdir={tmp_path}", f"--out={out}", "--step=7"])
  assert calls == [(str(tmp_path), 7)]
  assert NumpyPolicy.load(out).joint_names == tuple(smoke_config.env.joint_names)


@pytest.mark.parametrize("mode, expected", [("morl", None), ("baseline", (2.0, 0.0, 1.0)), ("sorl", (1.0, 1.0, 1.0)),
                                            ("fixed", (0.5, 1.5, 2.0))])
def test_export_records_the_training_preference_and_deploy_tools_use_it(params, smoke_config, tmp_path, mode,
                                                                        expected):
  config = smoke_config.copy_and_resolve_references()
  config.env.mode, config.env.fixed_preference = mode, (0.5, 1.5, 2.0)
  export.export_policy(config, params, tmp_path / "p.npz")
  policy = NumpyPolicy.load(tmp_path / "p.npz")
  assert policy.trained_preference == expected
  notes = []
  chosen = sim2sim.choose_preference(policy, (0.0, 2.0, 1.0), log=notes.append)
  if expected is None:  # a MORL policy takes what it is asked, (1, 1, 1) by default
    assert chosen == (0.0, 2.0, 1.0) and sim2sim.choose_preference(policy, None) == (1.0, 1.0, 1.0) and not notes
  else:
    assert chosen == expected and "trained with the preference" in notes[0]


# ---------------------------------------------------------------------------------------- heading hold
def test_heading_hold_steers_back_to_the_heading_the_command_implies():
  hold = HeadingHold(gain=2.0, control_dt=0.1, max_yaw_rate=1.0)
  np.testing.assert_allclose(hold([1.0, 0.2, 0.5], 3.0), [1.0, 0.2, 0.5])  # the first heading is the target
  # The target turned 0.05 rad at 0.5 rad/s; a robot still at 3.0 rad is steered at 0.5 + 2 * 0.05.
  np.testing.assert_allclose(hold([1.0, 0.2, 0.5], 3.0), [1.0, 0.2, 0.6])
  # Target 3.1 rad, heading -3.1 rad: 0.08 rad apart across +-pi, not 6.2.
  np.testing.assert_allclose(hold([1.0, 0.0, 0.0], -3.1)[2], 2.0 * (6.2 - 2 * np.pi), atol=1e-9)
  np.testing.assert_allclose(hold([1.0, 0.0, 0.0], 2.0)[2], 1.0)  # 1.1 rad behind: clipped to the bound
  hold.reset()
  np.testing.assert_allclose(hold([0.0, 0.0, 0.0], 2.0), [0.0, 0.0, 0.0])


def test_heading_hold_bounds_come_from_the_policy_and_bad_inputs_are_refused(exported, smoke_config):
  policy = NumpyPolicy.load(exported)
  hold = HeadingHold.for_policy(policy, 1.5)
  assert hold.control_dt == policy.control_dt
  assert hold.max_yaw_rate == max(abs(x) for x in smoke_config.env.command_yaw_rate)
  for gain in (-0.5, np.nan):
    with pytest.raises(ValueError, match="gain must be finite and >= 0"):
      HeadingHold(gain, 0.02, 1.0)
  with pytest.raises(ValueError, match="command must have shape"):
    hold([1.0, 0.0], 0.0)
  with pytest.raises(ValueError, match="heading holds non-finite"):
    hold([1.0, 0.0, 0.0], np.nan)
