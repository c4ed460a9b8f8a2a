"""The training CLI: `python -m mjx_morl.train --config=configs/t1.py --workdir=DIR [--config.x=y ...]`.

Host loop only: each call runs `run.steps_per_call` compiled train steps (ppo.jit_steps), then this module
logs (tqdm, DIR/metrics.jsonl, TensorBoard in DIR/tb) and checkpoints (DIR/checkpoints/<train step>).
Running the same command again resumes from the latest checkpoint; Ctrl-C / SIGTERM saves one first.
"""
import json
import os
import signal
import sys
import threading
import time
from concurrent import futures
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import tensorboardX
import tqdm
from absl import app, flags, logging
from ml_collections import config_flags

from mjx_morl import checkpoint, networks, ppo, warm_start
from mjx_morl import config as config_lib
from mjx_morl.envs import t1

LOSS_KEYS = ("loss/total", "loss/policy", "loss/value", "loss/reconstruction")


class Diverged(RuntimeError):
  """A non-finite loss: the run stops and keeps the last good checkpoint."""


class Interrupted(KeyboardInterrupt):
  """A Ctrl-C or SIGTERM the training loop handled: it saved what it could and logged where."""


# What a command reports as `FATAL: <message>` (a bad config, file or checkpoint, a NaN loss) instead of a traceback.
USER_ERRORS = (ValueError, FileNotFoundError, checkpoint.CheckpointError, Diverged)
COMPILATION_CACHE = os.path.expanduser("~/.cache/mjx_morl/xla")


class Setup(NamedTuple):
  """What a run compiles once; `run` builds it, tests may build it once and pass it to several runs."""
  env: t1.T1Env
  nets: networks.Networks
  init_fn: Callable  # rng -> TrainState (sharded)
  call: Callable  # TrainState -> (TrainState, metrics [steps_per_call]), state donated
  sharding: ppo.TrainState
  template: ppo.TrainState  # abstract shapes of the state
  statistics_rollout: Callable | None = None  # a warm start's rollout (warm_start.statistics_rollout)


def setup(cfg, mesh=None) -> Setup:
  mesh = ppo.make_mesh() if mesh is None else mesh
  env = t1.T1Env(cfg.env, cfg.reward, cfg.perturb)
  nets = networks.make_networks(cfg.network, env.observation_size, env.action_size, env.num_objectives)
  init_fn, train_step = ppo.make_train_step(cfg, env, nets, mesh)
  template = jax.eval_shape(init_fn, jax.random.PRNGKey(0))
  sharding = ppo.state_sharding(template, mesh)
  return Setup(env, nets, init_fn, ppo.jit_steps(train_step, sharding, cfg.run.steps_per_call), sharding, template,
               warm_start.statistics_rollout(cfg, env, nets))


def run(cfg, workdir: str, *, max_calls: int | None = None, built: Setup | None = None, log=print,
        compiled: futures.Future | None = None, on_training: Callable[[], None] | None = None):
  """Trains until `num_timesteps` (or `max_calls` calls), resuming from WORKDIR's latest checkpoint.

  `compiled` is `compile_ahead(built)` started earlier (mjx_morl.pipeline); without it a new run starts its own.
  `on_training` is called once the first train call has returned, e.g. to compile the next stages meanwhile.
  Returns the final TrainState. Raises ValueError for a bad or incompatible config, Diverged on a NaN loss.
  """
  watch = _Stopwatch()
  workdir = os.path.abspath(workdir)
  sizes = config_lib.derived_sizes(cfg, jax.device_count())
  log(f"devices: {jax.devices()}")
  log(f"sizes: {sizes}")
  resume_step = checkpoint.latest_step(workdir)
  saved_cfg = None if resume_step is None else checkpoint.load_config(workdir, resume_step)
  if saved_cfg is not None:  # refuse before compiling anything
    config_lib.check_resumable(saved_cfg, cfg)
    if cfg.run.init_policy:
      log(f"run.init_policy is not used: resuming checkpoint {resume_step} of {workdir}")
  init = warm_start.load(cfg) if cfg.run.init_policy and saved_cfg is None else None
  built = setup(cfg) if built is None else built
  watch.lap("setup")
  # Without `compiled`, a resumed run compiles only once its checkpoint has been read, so that a bad checkpoint's
  # error exits at once: at its first call, or beside the resets of a checkpoint without env states.
  if saved_cfg is None:
    rollout_ahead = None
    if compiled is None:
      compiled = compile_ahead(built)
      if compiled is not None and init is not None and built.statistics_rollout is not None:
        # A third thread: the warm start's rollout compiles beside the init instead of after it on this one.
        rollout_ahead = _on_thread([_rollout_compile(built)])
    state = built.init_fn(jax.random.PRNGKey(cfg.seed))
    watch.lap("state init")
    if init is not None:
      if rollout_ahead is not None:
        rollout_ahead.result()
      state = warm_start.seed(cfg, built.statistics_rollout, built.sharding, state, init)
      watch.lap("warm-start rollout")
      noise = (f"exploration noise (mean std {float(np.mean(init.exploration_std)):.3f})"
               if init.exploration_std is not None else f"a fresh exploration noise "
               f"(network.init_noise_std={cfg.network.init_noise_std}: the export holds none)")
      log(f"seeded the encoder, actor, normalizer and {noise} from {cfg.run.init_policy}")
  else:
    def fresh_episodes():
      # Called once the checkpoint has been read: the train call then compiles on a thread beside these resets.
      nonlocal compiled
      compiled = compile_ahead(built) if compiled is None else compiled
      return _fresh_env_state(cfg, built, resume_step * sizes.env_steps_per_train_step, resume_step)
    state, _ = checkpoint.restore(workdir, built.template, built.sharding, resume_step, fresh_env_state=fresh_episodes)
    watch.lap("checkpoint restore")
    log(f"resumed from checkpoint {resume_step} ({int(state.env_steps)} env steps)" + (
        "" if checkpoint.holds_env_states(saved_cfg)
        else " with fresh episodes: it holds no env states (run.checkpoint_env_states=False)"))
  os.makedirs(workdir, exist_ok=True)
  with open(os.path.join(workdir, "config.json"), "w") as f:
    f.write(config_lib.to_json(cfg))
  metrics_path = os.path.join(workdir, "metrics.jsonl")
  _truncate_metrics(metrics_path, int(state.env_steps))
  if int(state.iteration) >= sizes.last_train_step:
    log(f"nothing to train: checkpoint {int(state.iteration)} ({int(state.env_steps)} env steps) is where this run "
        f"stops; " + ("raise --config.run.stop_at_env_steps, or set it to 0, to train on along the same schedule"
                      if sizes.last_train_step < sizes.num_train_steps else "raise --config.num_timesteps to train on"))
  return _loop(cfg, workdir, sizes, built, state, max_calls, metrics_path, log, compiled, watch, on_training)


def compile_ahead(built: Setup, *, before_training: bool = False) -> futures.Future | None:
  """The train call compiled on a thread, so that the state's init and a warm start's rollout (compiled on a thread
  of its own by `run`) run meanwhile: XLA releases the GIL while it compiles. With `before_training`, the init and
  the rollout are compiled after it on the same thread, for a stage that starts once an earlier one has trained
  (mjx_morl.pipeline). None for a call that is not jitted (tests wrap it).

  An executor's thread, not a daemon one: Python aborts a daemon still inside XLA when it exits. The commands exit
  through `exit_promptly`, so an exit meanwhile (Ctrl-C, an error) does not wait for the compile either.
  """
  if not hasattr(built.call, "lower"):
    return None
  jobs = [lambda: built.call.lower(ppo.placed_shapes(built.template, built.sharding)).compile()]
  if before_training:
    jobs.append(lambda: built.init_fn.lower(jax.random.PRNGKey(0)).compile())
    if built.statistics_rollout is not None:
      jobs.append(_rollout_compile(built))
  return _on_thread(jobs)


def _rollout_compile(built: Setup) -> Callable:
  args = warm_start.statistics_rollout_args(built.template, built.sharding)
  return lambda: built.statistics_rollout.lower(*args).compile()


def _on_thread(jobs) -> futures.Future:
  """`jobs` run in order on a new executor thread (see compile_ahead); its result raises what one of them raised."""
  pool = futures.ThreadPoolExecutor(max_workers=1)
  done = pool.submit(lambda: [job() for job in jobs])
  pool.shutdown(wait=False)  # the thread ends with the jobs
  return done


def _fresh_env_state(cfg, built: Setup, env_steps: int, resume_step: int):
  """New episodes for all envs at the curriculum level of `env_steps`, placed like the train state's."""
  level = jnp.clip(env_steps / cfg.num_timesteps, 0.0, 1.0)
  keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(cfg.seed), resume_step), cfg.num_envs)
  reset = jax.jit(jax.vmap(built.env.reset, in_axes=(0, None)), out_shardings=built.sharding.env_state)
  return reset(keys, level)


def _loop(cfg, workdir, sizes, built, state, max_calls, metrics_path, log, compiled, watch, on_training):
  saved = int(state.iteration) if checkpoint.latest_step(workdir) is not None else None
  total = sizes.last_train_step * sizes.env_steps_per_train_step
  writer = tensorboardX.SummaryWriter(os.path.join(workdir, "tb"))
  bar = tqdm.tqdm(total=total, initial=min(int(state.env_steps), total), unit="step", unit_scale=True,
                  dynamic_ncols=True)
  stop = _StopRequest()
  previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
  calls = 0
  try:
    while int(state.iteration) < sizes.last_train_step and (max_calls is None or calls < max_calls):
      if calls == 0 and compiled is not None:
        compiled.result()  # raises what compiling it raised; the call below then finds it in jit's cache
        watch.lap("waiting for the compile")
      start = time.perf_counter()
      state, metrics = built.call(state)
      metrics = {k: float(np.mean(v)) for k, v in jax.device_get(metrics).items()}
      elapsed = time.perf_counter() - start
      if calls == 0:
        watch.lap("first train call" + ("" if compiled is not None else " (compile included)"))
        log(watch.summary())
        if on_training is not None:
          on_training()
      bad = [k for k in LOSS_KEYS if not np.isfinite(metrics[k])]
      if bad:
        raise Diverged(f"Non-finite loss ({', '.join(f'{k}={metrics[k]}' for k in bad)}) at train step "
                       f"{int(state.iteration)}; stopping without saving this state. The last good checkpoint "
                       f"({saved}) is kept in {checkpoint.directory(workdir)}; lower ppo.learning_rate or "
                       f"ppo.max_grad_norm and start a new workdir, or resume from it.")
      calls += 1
      env_steps = int(state.env_steps)
      metrics["train/sps"] = cfg.run.steps_per_call * sizes.env_steps_per_train_step / elapsed
      if calls % cfg.run.log_every == 0:
        _log_metrics(metrics_path, writer, env_steps, int(state.iteration), metrics)
      bar.update(min(env_steps, total) - bar.n)
      bar.set_postfix({"sps": f"{metrics['train/sps']:.3g}", "reward": f"{metrics['reward/total']:.3f}"})
      if calls % cfg.run.checkpoint_every == 0 or stop.requested:
        saved = checkpoint.save(workdir, state, cfg, cfg.run.keep_checkpoints)
      if stop.requested:
        raise KeyboardInterrupt
    if saved != int(state.iteration):
      saved = checkpoint.save(workdir, state, cfg, cfg.run.keep_checkpoints)
  except KeyboardInterrupt:
    if _finite(state.params) and saved != int(state.iteration):
      saved = checkpoint.save(workdir, state, cfg, cfg.run.keep_checkpoints)
    log(f"interrupted: checkpoint {saved} is in {checkpoint.directory(workdir)}; rerun the command to resume")
    raise Interrupted from None
  finally:
    for sig, handler in previous.items():
      signal.signal(sig, handler)
    bar.close()
    writer.close()
  return state


class _Stopwatch:
  """Seconds per startup phase: the log line that says where the time to the first train step went."""

  def __init__(self):
    self.start = self.last = time.perf_counter()
    self.phases = {}

  def lap(self, phase: str) -> None:
    now = time.perf_counter()
    self.phases[phase] = now - self.last
    self.last = now

  def summary(self) -> str:
    parts = ", ".join(f"{phase} {seconds:.1f}" for phase, seconds in self.phases.items())
    return f"first train step done {self.last - self.start:.1f} s after the start ({parts}; seconds)"


class _StopRequest:
  """Signal handler: Ctrl-C or SIGTERM asks the loop to stop after the call in flight, save and exit.

  A call donates its input buffers, so stopping inside one would leave no state to save; a second Ctrl-C
  raises at once, and the state is saved only if it is intact. Python runs a handler only once the call in
  flight (or the first call's compile) returns, so no signal cuts one short.
  """

  def __init__(self):
    self.requested = False

  def __call__(self, signum, frame):
    del signum, frame
    if self.requested:
      raise KeyboardInterrupt
    self.requested = True


def _finite(params) -> bool:
  """False for NaN params, or for a state whose buffers were donated to a call that Ctrl-C cut short."""
  try:
    leaves = jax.tree.leaves(jax.device_get(params))
  except RuntimeError:
    return False
  return all(np.all(np.isfinite(x)) for x in leaves if np.issubdtype(np.asarray(x).dtype, np.floating))


def _log_metrics(path, writer, env_steps, iteration, metrics):
  with open(path, "a") as f:
    f.write(json.dumps({"env_steps": env_steps, "iteration": iteration, **metrics}) + "\n")
  for k, v in metrics.items():
    writer.add_scalar(k, v, env_steps)
  writer.flush()


def _truncate_metrics(path, env_steps):
  """Drops lines written after the checkpoint being resumed, so a resumed metrics.jsonl reads as one run."""
  if not os.path.exists(path):
    return
  with open(path) as f:
    lines = [line for line in f if line.strip() and json.loads(line)["env_steps"] <= env_steps]
  with open(path, "w") as f:
    f.writelines(lines)


def _parse_flags(argv):
  """absl's parser, after naming the valid keys for an unknown `--config.a.b` (config_flags does not)."""
  path = next((a.split("=", 1)[1] for a in argv[1:] if a.startswith("--config=")), None)
  if path is not None and os.path.exists(path):
    try:
      config_lib.check_override_keys(config_lib.load(path), argv[1:])
    except ValueError as e:
      sys.exit(f"FATAL: {e}")
  try:
    return flags.FLAGS(argv)
  except flags.Error as e:  # a value of the wrong type, e.g. --config.env.stand_when_still=maybe
    sys.exit(f"FATAL: {e}")


def _define_flags():
  """Defined only when this module is the program, so that bench.py can import `setup` and define its own."""
  config_flags.DEFINE_config_file("config", "configs/t1.py", "Config file with get_config().")
  flags.DEFINE_string("workdir", None, "Run directory: metrics.jsonl, tb/, checkpoints/.", required=True)
  flags.DEFINE_integer("max_calls", None, "Stop (with a checkpoint) after this many calls, as an interruption "
                       "would; rerun without it to continue.")
  flags.DEFINE_string("compilation_cache", COMPILATION_CACHE,
                      "Persistent XLA compilation cache ('' = off); a resumed run skips recompiling.")


def configure_host(compilation_cache: str) -> None:
  """A training command's process settings: Orbax's INFO lines off, the persistent XLA cache ('' = off)."""
  logging.set_verbosity(logging.WARNING)  # Orbax logs every file it writes at INFO
  if compilation_cache:
    jax.config.update("jax_compilation_cache_dir", compilation_cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def main(argv):
  del argv
  f = flags.FLAGS
  configure_host(f.compilation_cache)
  try:
    run(f.config, f.workdir, max_calls=f.max_calls, log=lambda s: tqdm.tqdm.write(s))
  except USER_ERRORS as e:
    exit_promptly(f"FATAL: {e}", 1)
  except Interrupted:
    exit_promptly("", 130)  # the loop has said where its checkpoint is
  except KeyboardInterrupt:  # before the loop: setup, compiles, the init or a checkpoint's restore
    exit_promptly("interrupted before the first train step: nothing new was saved; rerun the same command", 130)


def exit_promptly(message: str, code: int):
  """Prints `message` (if any) and exits with `code`, without waiting for threads still compiling (compile_ahead).

  Python joins such threads before it exits: after a Ctrl-C while the pipeline's later stages compiled, over 40 s on
  an H200 (docs/RESULTS.md). What a rerun needs (checkpoints, exports, timing.json) is written by then, and the
  programs compile again on the rerun, so the process ends at once instead.
  """
  if message:
    print(message, file=sys.stderr)
  if not any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
    sys.exit(code)
  sys.stdout.flush()
  sys.stderr.flush()
  os._exit(code)  # skips the join, and the interpreter's teardown under a thread that is inside XLA


if __name__ == "__main__":
  _define_flags()
  app.run(main, flags_parser=_parse_flags)
