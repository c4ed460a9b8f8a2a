"""The host loop: resume equals an uninterrupted run, Ctrl-C, NaN, incompatible and corrupted checkpoints, CLI."""
import json
import os
import shutil
import signal
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_morl import checkpoint, export, ppo, train, warm_start
from mjx_morl.envs import t1
from mjx_morl import config as config_lib
from xla_compiles import xla_compiles

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
quiet = lambda *_: None


@pytest.fixture(scope="module")
def built(fresh_jax_caches, smoke_config):
  return train.setup(smoke_config)


def _wrap(built, on_call, action):
  """`built` whose `on_call`-th call first does `action(state)` (raise, or return a changed state)."""
  count = [0]

  def call(state):
    count[0] += 1
    if count[0] == on_call:
      state = action(state)
    return built.call(state)
  return built._replace(call=call)


def _interrupt(state):
  raise KeyboardInterrupt


def _nan_params(state):
  return state.replace(params=jax.tree.map(
      lambda x: x * jnp.nan if jnp.issubdtype(x.dtype, jnp.floating) else x, state.params))


@pytest.fixture(scope="module")
def uninterrupted(smoke_config, built, tmp_path_factory):
  workdir = str(tmp_path_factory.mktemp("uninterrupted"))
  with xla_compiles() as compiled:
    state = jax.device_get(train.run(smoke_config, workdir, built=built, log=quiet))
  return workdir, state, compiled


def _lines(workdir):
  with open(os.path.join(workdir, "metrics.jsonl")) as f:
    return [json.loads(line) for line in f]


def _assert_same_run(a, b):
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_outputs_of_a_run(smoke_config, uninterrupted):
  workdir, state, compiled = uninterrupted
  assert compiled.count("jit(many)") == 1  # compiled ahead, on a thread; the first call found it
  sizes = config_lib.derived_sizes(smoke_config, jax.device_count())
  lines = _lines(workdir)
  assert [l["env_steps"] for l in lines] == [(i + 1) * sizes.env_steps_per_train_step
                                             for i in range(sizes.num_train_steps)]
  for key in ("train/sps", "loss/policy", "loss/reconstruction", "loss/force_reconstruction", "reward/total",
              "objective/force", "env/episode_length", "env/falls", "curriculum/level", "train/approx_kl"):
    assert all(np.isfinite(l[key]) for l in lines), key
  assert os.listdir(os.path.join(workdir, "tb"))
  assert checkpoint.latest_step(workdir) == sizes.num_train_steps == int(state.iteration)
  cfg, params = checkpoint.restore_policy(workdir)
  assert config_lib.to_json(cfg) == config_lib.to_json(smoke_config)
  _assert_same_run(params, state.params)


def test_ctrl_c_then_resume_equals_uninterrupted(smoke_config, built, uninterrupted, tmp_path):
  workdir = str(tmp_path)
  with pytest.raises(train.Interrupted):  # the loop's, after which the CLI adds no line
    train.run(smoke_config, workdir, built=_wrap(built, 2, _interrupt), log=quiet)
  assert checkpoint.latest_step(workdir) == 1  # saved on Ctrl-C
  state = train.run(smoke_config, workdir, built=built, log=quiet)
  _assert_same_run(jax.device_get(state), uninterrupted[1])
  drop = lambda lines: [{k: v for k, v in l.items() if k != "train/sps"} for l in lines]
  assert drop(_lines(workdir)) == drop(_lines(uninterrupted[0]))


def _send(sig):
  def action(state):
    os.kill(os.getpid(), sig)  # delivered while this call is in flight, after its buffers are donated
    return state
  return action


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_a_call_saves_its_result_then_resume_equals_uninterrupted(
    smoke_config, built, uninterrupted, tmp_path, sig):
  workdir = str(tmp_path)
  with pytest.raises(train.Interrupted):  # the loop's, after which the CLI adds no line
    train.run(smoke_config, workdir, built=_wrap(built, 1, _send(sig)), log=quiet)
  assert checkpoint.latest_step(workdir) == 1  # the call in flight finished and was saved
  assert signal.getsignal(sig) is not None and not isinstance(signal.getsignal(sig), train._StopRequest)  # pylint: disable=protected-access
  state = train.run(smoke_config, workdir, built=built, log=quiet)
  _assert_same_run(jax.device_get(state), uninterrupted[1])


def test_max_calls_then_resume_equals_uninterrupted(smoke_config, built, uninterrupted, tmp_path):
  workdir = str(tmp_path)
  train.run(smoke_config, workdir, max_calls=1, built=built, log=quiet)
  assert checkpoint.latest_step(workdir) == 1
  messages = []
  _assert_same_run(jax.device_get(train.run(smoke_config, workdir, built=built, log=messages.append)),
                   uninterrupted[1])
  # Its checkpoint holds the env states: nothing to build beside the compile, which the first call does.
  startup = [m for m in messages if m.startswith("first train step done")]
  assert len(startup) == 1 and ", checkpoint restore " in startup[0], messages
  assert ", first train call (compile included) " in startup[0], startup


def test_stop_at_env_steps_stops_early_then_resume_runs_the_schedule_to_its_end(smoke_config, built, uninterrupted,
                                                                                 tmp_path):
  workdir, cfg = str(tmp_path), smoke_config.copy_and_resolve_references()
  sizes = config_lib.derived_sizes(cfg, jax.device_count())
  cfg.run.stop_at_env_steps = sizes.env_steps_per_train_step - 1  # reached by the first train step
  assert int(train.run(cfg, workdir, built=built, log=quiet).iteration) == checkpoint.latest_step(workdir) == 1
  assert len(_lines(workdir)) == 1 < len(_lines(uninterrupted[0]))
  messages = []
  train.run(cfg, workdir, built=built, log=messages.append)  # the same command again: it says how to go on
  assert any("stop_at_env_steps" in m for m in messages if m.startswith("nothing to train"))
  cfg.run.stop_at_env_steps = 0  # the same schedule, so the run goes on as if it had never stopped
  _assert_same_run(jax.device_get(train.run(cfg, workdir, built=built, log=quiet)), uninterrupted[1])


def _size(path) -> int:
  return sum(os.path.getsize(os.path.join(root, f)) for root, _, files in os.walk(path) for f in files)


def _corrupt(workdir):
  latest = os.path.join(checkpoint.directory(workdir), str(checkpoint.latest_step(workdir)))
  for item in ("state", "params"):
    for root, _, files in os.walk(os.path.join(latest, item)):
      for name in files:
        with open(os.path.join(root, name), "wb") as f:
          f.write(b"garbage")


def test_checkpoint_without_env_states_is_small_and_resumes_with_fresh_episodes(
    smoke_config, built, uninterrupted, tmp_path, monkeypatch):
  cfg = smoke_config.copy_and_resolve_references()
  cfg.run.checkpoint_env_states = False
  workdir, full = str(tmp_path / "light"), str(tmp_path / "full")
  saved = jax.device_get(train.run(cfg, workdir, max_calls=1, built=built, log=quiet))
  train.run(smoke_config, full, max_calls=1, built=built, log=quiet)
  env_bytes = sum(x.nbytes for x in jax.tree.leaves(saved.env_state))
  assert _size(checkpoint.directory(full)) - _size(checkpoint.directory(workdir)) > 0.5 * env_bytes
  with pytest.raises(checkpoint.CheckpointError, match="holds no env states"):
    checkpoint.restore(workdir, built.template, built.sharding)
  # A bad one is refused before its fresh episodes are built or the train call compiles beside them, so its error
  # exits at once instead of after that compile.
  broken = str(tmp_path / "broken")
  shutil.copytree(workdir, broken)
  _corrupt(broken)
  started = []
  monkeypatch.setattr(train, "compile_ahead", lambda *a, **k: started.append(a))
  with pytest.raises(checkpoint.CheckpointError, match="corrupted"):
    train.run(cfg, broken, built=built, log=quiet)
  assert not started
  monkeypatch.undo()

  messages = []
  resumed = jax.device_get(train.run(cfg, workdir, max_calls=0, built=built, log=messages.append))
  assert any("fresh episodes" in m for m in messages)
  for name in ("params", "opt_state", "rng", "env_steps", "iteration", "learning_rate", "curriculum"):
    _assert_same_run(getattr(resumed, name), getattr(saved, name))
  np.testing.assert_array_equal(resumed.env_state.info.step, 0)  # every episode starts afresh
  messages = []
  finished = jax.device_get(train.run(cfg, workdir, built=built, log=messages.append))
  assert int(finished.env_steps) == int(uninterrupted[1].env_steps)
  startup = [m for m in messages if m.startswith("first train step done")]
  assert len(startup) == 1 and "(setup " in startup[0], messages
  # The train call compiled beside the fresh episodes' resets: the first call waited for it, not compiled it.
  assert ", checkpoint restore " in startup[0] and ", waiting for the compile " in startup[0], startup
  assert ", first train call " in startup[0] and "compile included" not in startup[0], startup


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(smoke_config, built, tmp_path):
  workdir = str(tmp_path)
  with pytest.raises(train.Diverged, match="Non-finite loss.*last good checkpoint \\(1\\)"):
    train.run(smoke_config, workdir, built=_wrap(built, 2, _nan_params), log=quiet)
  assert checkpoint.latest_step(workdir) == 1
  _, params = checkpoint.restore_policy(workdir)
  assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(params.actor))
  assert len(_lines(workdir)) == 1  # the NaN call is not logged either


def test_incompatible_checkpoint_refuses_naming_the_keys(smoke_config, built, uninterrupted):
  cfg = smoke_config.copy_and_resolve_references()
  cfg.ppo.learning_rate = 0.5
  cfg.network.latent_size = 3
  with pytest.raises(ValueError, match="network.latent_size.*ppo.learning_rate"):
    train.run(cfg, uninterrupted[0], built=built, log=quiet)


def test_corrupted_checkpoint_gives_a_clear_error(smoke_config, built, uninterrupted, tmp_path):
  workdir = str(tmp_path / "run")
  shutil.copytree(uninterrupted[0], workdir)
  _corrupt(workdir)
  with pytest.raises(checkpoint.CheckpointError, match="corrupted"):
    train.run(smoke_config, workdir, built=built, log=quiet)
  with pytest.raises(checkpoint.CheckpointError, match="corrupted"):
    checkpoint.restore_policy(workdir)
  with pytest.raises(checkpoint.CheckpointError, match="No checkpoint"):
    checkpoint.restore_policy(str(tmp_path / "empty"))


def _cli(*args):
  env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT}
  return subprocess.run([sys.executable, "-m", "mjx_morl.train", "--config=configs/smoke.py", *args], cwd=ROOT,
                        env=env, capture_output=True, text=True, timeout=300)


def test_cli_unknown_key_names_the_valid_keys(tmp_path):
  proc = _cli(f"--workdir={tmp_path}", "--config.ppo.learnig_rate=1e-3")
  assert proc.returncode != 0
  assert "learnig_rate" in proc.stderr and "learning_rate" in proc.stderr and "num_minibatches" in proc.stderr


def test_cli_value_of_the_wrong_type_is_one_fatal_line(tmp_path):
  proc = _cli(f"--workdir={tmp_path}", "--config.perturb.force_follows_heading=maybe")
  assert proc.returncode != 0 and "Traceback" not in proc.stderr
  assert proc.stderr.strip().splitlines()[-1].startswith("FATAL: flag --config.perturb.force_follows_heading=maybe")
  assert not os.path.exists(os.path.join(tmp_path, "checkpoints"))


def test_cli_sizes_that_do_not_divide(tmp_path):
  proc = _cli(f"--workdir={tmp_path}", "--config.ppo.num_minibatches=3")
  assert proc.returncode != 0
  assert "ppo.num_minibatches" in proc.stderr and "divisor of 32" in proc.stderr
  assert not os.path.exists(os.path.join(tmp_path, "checkpoints"))


@pytest.fixture(scope="module")
def trained_export(uninterrupted, tmp_path_factory):
  path = str(tmp_path_factory.mktemp("init") / "policy.npz")
  export.export_policy(*checkpoint.restore_policy(uninterrupted[0]), path)
  return path


def test_init_policy_seeds_a_new_run_then_resume_ignores_it(smoke_config, built, uninterrupted, trained_export,
                                                            tmp_path):
  trained = uninterrupted[1]
  cfg = smoke_config.copy_and_resolve_references()
  cfg.run.init_policy = trained_export
  messages = []
  with xla_compiles(main_thread_only=True) as on_main:
    seeded = jax.device_get(train.run(cfg, str(tmp_path), max_calls=0, built=built, log=messages.append))
  assert "jit(rollout)" not in on_main, on_main  # compiled on a thread beside the init
  assert any("seeded" in m and "exploration noise (mean std" in m for m in messages)
  fresh = jax.device_get(built.init_fn(jax.random.PRNGKey(cfg.seed)))
  for name in ("encoder", "actor"):
    _assert_same_run(getattr(seeded.params, name), getattr(trained.params, name))
  for name in ("critic", "decoder"):  # not in the export: as a fresh run's
    _assert_same_run(getattr(seeded.params, name), getattr(fresh.params, name))
  # The noise the trained run ended with (its updates moved it off the fresh one), not a fresh one.
  assert np.max(np.abs(trained.params.log_std - fresh.params.log_std)) > 1e-4
  np.testing.assert_allclose(seeded.params.log_std, trained.params.log_std, rtol=1e-5, atol=1e-6)
  norm = seeded.params.normalizer
  for key in ("actor", "history"):
    np.testing.assert_array_equal(norm.mean[key], trained.params.normalizer.mean[key])
    np.testing.assert_allclose(norm.std[key], trained.params.normalizer.std[key], rtol=1e-6)
  assert int(norm.count) == cfg.num_timesteps
  assert float(seeded.learning_rate) == pytest.approx(ppo.LR_BOUNDS[0])  # the KL schedule's floor
  # The privileged statistics come from a rollout: the trunk moves, and sits above the ground.
  privileged_std = norm.std["privileged"]
  assert np.all(np.isfinite(privileged_std)) and np.all(privileged_std >= ppo.NORMALIZER_STD_MIN)
  for name in ("linear_velocity", "height"):
    assert np.all(privileged_std[t1.PRIVILEGED_SLICES[name]] > ppo.NORMALIZER_STD_MIN), name
  assert 0.2 < norm.mean["privileged"][t1.PRIVILEGED_SLICES["height"]][0] < 1.0

  messages = []
  finished = jax.device_get(train.run(cfg, str(tmp_path), built=built, log=messages.append))
  assert any("not used: resuming checkpoint 0" in m for m in messages)
  assert int(finished.params.normalizer.count) == cfg.num_timesteps + int(finished.env_steps)
  assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(finished.params))


def test_init_policy_without_noise_starts_it_fresh_and_a_bad_one_is_refused(smoke_config, trained_export,
                                                                            rewrite_export, tmp_path):
  cfg = smoke_config.copy_and_resolve_references()
  fresh = jnp.full((12,), np.log(cfg.network.init_noise_std), jnp.float32)

  def with_noise(name, std):
    def noise(meta):
      meta.pop("exploration_std")  # the trained export holds it
      return meta if std is None else {**meta, "exploration_std": std}
    cfg.run.init_policy = str(rewrite_export(trained_export, tmp_path / name, metadata=noise))
    return warm_start.load(cfg)

  older = with_noise("older.npz", None)  # an export written before the noise was
  assert older.exploration_std is None
  np.testing.assert_array_equal(warm_start.initial_log_std(older, fresh), fresh)
  given = with_noise("given.npz", [0.1] * 6 + [0.2] * 6)
  np.testing.assert_allclose(warm_start.initial_log_std(given, fresh), np.log([0.1] * 6 + [0.2] * 6), rtol=1e-6)
  for name, std in (("short.npz", [0.1] * 11), ("negative.npz", [0.1] * 11 + [-0.1])):
    with pytest.raises(ValueError, match="exploration_std must be 12 positive numbers"):
      with_noise(name, std)


def test_init_policy_that_does_not_fit_is_refused_before_compiling(smoke_config, trained_export, tmp_path):
  cfg = smoke_config.copy_and_resolve_references()
  cfg.run.init_policy = trained_export
  cfg.env.history_length = 2
  cfg.network.actor_hidden = (8,)
  with pytest.raises(ValueError, match=r"env.history_length: export 3 vs config 2.*actor layer sizes"):
    train.run(cfg, str(tmp_path / "bad"), log=quiet)  # no `built`: a late check would compile first
  cfg.run.init_policy = str(tmp_path / "missing.npz")
  with pytest.raises(FileNotFoundError, match="No exported policy"):
    train.run(cfg, str(tmp_path / "missing"), log=quiet)
  assert not os.path.exists(tmp_path / "bad") and not os.path.exists(tmp_path / "missing")


def test_train_call_compiled_ahead_is_the_one_the_first_call_uses():
  """A new run compiles the train call on a thread while it inits and seeds its state; that only saves time if
  jit's own call then finds the executable instead of compiling again (a JAX behaviour, so it is checked)."""
  sharding = jax.sharding.NamedSharding(ppo.make_mesh(), jax.sharding.PartitionSpec())
  make_call = lambda: ppo.jit_steps(lambda s: (jnp.cos(s) * 2.0, {"sum": s.sum()}), sharding, 3)
  template = jax.ShapeDtypeStruct((16,), jnp.float32)
  built = train.Setup(None, None, None, make_call(), sharding, template)
  assert train.compile_ahead(built._replace(call=lambda s: built.call(s))) is None  # wrapped: nothing ahead
  train.compile_ahead(built).result()

  def compiles_of(call):
    state = jax.block_until_ready(jax.device_put(jnp.ones(16, jnp.float32), sharding))
    with xla_compiles() as names:
      out = jax.block_until_ready(call(state))
    return len(names), out
  assert compiles_of(make_call())[0] == 1  # a call not compiled ahead compiles at its first use
  count, (state, metrics) = compiles_of(built.call)
  assert count == 0
  expected = np.ones(16, np.float32)
  for _ in range(3):
    expected = np.cos(expected) * 2.0
  np.testing.assert_allclose(np.asarray(state), expected, rtol=1e-6)
  assert metrics["sum"].shape == (3,)

  def failing(s):
    raise ValueError("does not lower")
  with pytest.raises(ValueError, match="does not lower"):
    train.compile_ahead(built._replace(call=ppo.jit_steps(failing, sharding, 1))).result()


def test_an_exit_while_the_train_call_compiles_ahead_is_clean():
  """Python aborts a daemon thread still inside XLA at exit ("terminate called ..."): an error or Ctrl-C while a
  new run builds its state must exit through exit_promptly with its own status. That it does not wait for the compile
  is tested in test_pipeline.py, with a thread that never ends."""
  script = (
      "import sys, time, jax, jax.numpy as jnp\n"
      "from mjx_morl import ppo, train\n"
      "def slow(s):\n"
      "  for i in range(600):\n"  # some 10 s of XLA compile on a 2-core CPU
      "    s = jnp.sin(s @ s.T + i)\n"
      "  return s, {}\n"
      "sharding = jax.sharding.NamedSharding(ppo.make_mesh(), jax.sharding.PartitionSpec())\n"
      "call = ppo.jit_steps(slow, sharding, 1)\n"
      "compiled = train.compile_ahead(train.Setup(None, None, None, call, sharding,\n"
      "                                            jax.ShapeDtypeStruct((64, 64), jnp.float32)))\n"
      "time.sleep(1.5)\n"  # past tracing (which holds Python's lock), into XLA's compile
      "train.exit_promptly(f'FATAL: early error (compile done: {compiled.done()})', 1)\n"
      "print('not reached')\n")
  result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
  assert result.returncode == 1, result.stderr[-2000:]
  assert "FATAL: early error (compile done: False)" in result.stderr
  assert "terminate called" not in result.stderr
  assert "not reached" not in result.stdout
