"""Trains a policy's stages one after the other in one command, each seeded with the export of the stage before.

  python -m mjx_morl.pipeline --workdir=DIR [--stages=A.py,B.py,...] [--config.x=y ...]

The default stages make the main policy: configs/t1.py, configs/t1_finetune.py and configs/t1_track.py, each
later stage's `run.init_policy` replaced by the export of the stage before. A `--config.x=y` applies to every
stage. Stage i trains in DIR/<i>_<config name>/ and is exported to DIR/<i>_<config name>.npz; the last export is
the policy. The later stages' programs (train call, init, warm-start rollout) compile on threads once the first
stage has made its first train call, so only the first stage's compile is waited for, and it runs alone.

Rerunning the command resumes it: a stage whose export exists is skipped (once its export is checked to be of
this stage's settings), an interrupted stage resumes from its checkpoint. DIR/timing.json sums each stage's wall
clock, compile included, over the invocations: the time to policy.
"""
import argparse
import datetime
import json
import os
import sys
import time
from typing import NamedTuple

import jax
import ml_collections
import tqdm

from mjx_morl import checkpoint, export, inference, train
from mjx_morl import config as config_lib

DEFAULT_STAGES = ("configs/t1.py", "configs/t1_finetune.py", "configs/t1_track.py")
TIMING = "timing.json"


class Stage(NamedTuple):
  index: int  # from 1
  config_path: str
  cfg: ml_collections.ConfigDict  # with the overrides and, after the first stage, the seed's path
  name: str  # <index>_<config file name>
  workdir: str
  export: str


def plan(config_paths, overrides, workdir: str) -> list[Stage]:
  """The stages of `config_paths` with `overrides` (`--config.x=y` strings), each seeded by the one before.

  Raises FileNotFoundError or ValueError (a bad override, or sizes that do not divide) before anything compiles.
  """
  if not config_paths:
    raise ValueError("No stages: pass --stages=CONFIG.py[,CONFIG.py...]")
  workdir = os.path.abspath(workdir)
  stages = []
  for index, path in enumerate(config_paths, 1):
    cfg = config_lib.apply_overrides(config_lib.load(path), overrides)
    if stages:
      cfg.run.init_policy = stages[-1].export
    config_lib.derived_sizes(cfg, jax.device_count())
    name = f"{index}_{os.path.splitext(os.path.basename(path))[0]}"
    stages.append(Stage(index, path, cfg, name, os.path.join(workdir, name), os.path.join(workdir, name + ".npz")))
  return stages


def trained(stage: Stage) -> bool:
  """Whether the stage's export exists. Raises ValueError if it was trained with other settings than `stage`'s."""
  if not os.path.exists(stage.export):
    return False
  _, meta = inference.load_arrays(stage.export)
  differ = config_lib.incompatible_keys(config_lib.from_json(json.dumps(meta["config"])), stage.cfg)
  if differ:
    raise ValueError(f"{stage.export} was trained with other settings than stage {stage.index} ({stage.config_path}) "
                     f"has now; differing keys: {', '.join(differ)}. Use another --workdir, or delete the export "
                     f"(and the stages after it) to train it again.")
  return True


def run(config_paths, overrides, workdir: str, *, log=print) -> str:
  """Trains the stages not yet trained, in order; returns the last stage's export.

  Raises what `train.run` raises; on KeyboardInterrupt the stage in training keeps its checkpoint.
  """
  start = time.perf_counter()
  stages = plan(config_paths, overrides, workdir)
  pending = [s for s in stages if not trained(s)]
  for s in stages:
    if s not in pending:
      log(f"stage {s.index}/{len(stages)} ({s.config_path}): trained, {s.export}")
  os.makedirs(workdir, exist_ok=True)
  timing = os.path.join(workdir, TIMING)
  invocation = _record_invocation(timing)
  built = [train.setup(s.cfg) for s in pending]
  # The first stage compiles as a lone run does, beside its init and warm start; the later stages once it trains:
  # compiled beside it, they had slowed its startup to 166 s where the train call alone compiles in about 65 s
  # (H200, docs/RESULTS.md).
  ahead = {}

  def compile_later_stages():
    ahead.update({s.index: train.compile_ahead(b, before_training=True) for s, b in zip(pending[1:], built[1:])})
  for stage, setup in zip(pending, built):
    compiled = ahead.get(stage.index)  # None where the first stage trained no step: the run compiles its own
    seed = f", seeded from {stage.cfg.run.init_policy}" if stage.cfg.run.init_policy else ""
    log(f"stage {stage.index}/{len(stages)} ({stage.config_path}): training in {stage.workdir}{seed}")
    try:
      if compiled is not None:
        waited = time.perf_counter()
        compiled.result()
        log(f"stage {stage.index}/{len(stages)}: compiled ahead; {time.perf_counter() - waited:.1f} s waited for it")
      state = train.run(stage.cfg, stage.workdir, built=setup, log=log, compiled=compiled,
                        on_training=compile_later_stages if stage is pending[0] else None)
      env_steps = int(state.env_steps)
      partial = stage.export + ".partial"  # renamed once written: an export that exists is a finished stage's
      export.export_policy(stage.cfg, state.params, partial)
      os.replace(partial, stage.export)
      del state  # its env states, before the next stage allocates its own
    finally:
      now = time.perf_counter()
      done = os.path.exists(stage.export)
      steps = env_steps if done else _checkpointed_env_steps(stage.workdir)
      total = _record_stage(timing, invocation, stage, now - start, steps, done)
      start = now
    log(f"stage {stage.index}/{len(stages)} done: {steps:,} env steps; exported {stage.export}")
  if pending:
    log(f"time to policy: {total:.0f} s of wall clock, compile included, over all invocations ({timing})")
  return stages[-1].export


def _checkpointed_env_steps(workdir: str) -> int:
  step = checkpoint.latest_step(workdir)
  if step is None:
    return 0
  cfg = checkpoint.load_config(workdir, step)
  return step * config_lib.derived_sizes(cfg, jax.device_count()).env_steps_per_train_step


def _read(path: str) -> dict:
  if not os.path.exists(path):
    return {"stages": {}, "invocations": [], "time_to_policy_s": 0.0}
  with open(path) as f:
    return json.load(f)


def _write(path: str, timing: dict) -> None:
  with open(path + ".partial", "w") as f:
    json.dump(timing, f, indent=2)
  os.replace(path + ".partial", path)


def _record_invocation(path: str) -> int:
  timing = _read(path)
  timing["invocations"].append({"started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
      timespec="seconds"), "seconds": 0.0, "device": jax.devices()[0].device_kind})
  _write(path, timing)
  return len(timing["invocations"]) - 1


def _record_stage(path: str, invocation: int, stage: Stage, seconds: float, env_steps: int, done: bool) -> float:
  """Adds `seconds` to the stage and the invocation; returns the time to policy so far."""
  timing = _read(path)
  entry = timing["stages"].setdefault(stage.name, {"config": stage.config_path, "seconds": 0.0})
  entry.update(seconds=round(entry["seconds"] + seconds, 1), env_steps=env_steps, done=done)
  timing["invocations"][invocation]["seconds"] = round(timing["invocations"][invocation]["seconds"] + seconds, 1)
  timing["time_to_policy_s"] = round(sum(s["seconds"] for s in timing["stages"].values()), 1)
  _write(path, timing)
  return timing["time_to_policy_s"]


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m mjx_morl.pipeline", description=__doc__.splitlines()[0],
                                   epilog="Any --config.<key>=<value> applies to every stage.")
  parser.add_argument("--workdir", required=True, help="directory of the stages' workdirs, exports and timing.json")
  parser.add_argument("--stages", default=",".join(DEFAULT_STAGES), help="comma-separated config files, in order")
  parser.add_argument("--compilation_cache", default=train.COMPILATION_CACHE,
                      help="persistent XLA compilation cache ('' = off)")
  args, overrides = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
  train.configure_host(args.compilation_cache)
  try:
    policy = run([p for p in args.stages.split(",") if p], overrides, args.workdir, log=tqdm.tqdm.write)
  except train.USER_ERRORS as e:
    train.exit_promptly(f"FATAL: {e}", 1)
  except KeyboardInterrupt:
    train.exit_promptly("interrupted: rerun the same command to resume", 130)
  print(f"policy: {policy}")


if __name__ == "__main__":
  main()
