"""Throughput: `python -m mjx_morl.bench --config=configs/t1.py --num_envs=1024,4096 [--steps=..] [--out=bench.json]`.

For each number of envs, env steps per second of
  physics: `mjx.step` of the env's model, vmapped, n_substeps * steps physics steps (one env step = n_substeps);
  env:     vmapped `env.step` + `env.auto_reset` with zero actions;
  train:   the full compiled train step (rollout + GAE + SGD), as train.py runs it.
Compile times are measured apart (AOT `lower().compile()`), then each function runs once more for timing.
"""
import json
import sys
import time

import jax
import jax.numpy as jnp
from absl import app, flags, logging
from ml_collections import config_flags
from mujoco import mjx

from mjx_morl import train
from mjx_morl.envs import t1

_CONFIG = config_flags.DEFINE_config_file("config", "configs/t1.py", "Config file with get_config().")
_NUM_ENVS = flags.DEFINE_list("num_envs", ["1024"], "Comma-separated numbers of parallel envs.")
_STEPS = flags.DEFINE_integer("steps", 20, "Env steps per physics / env measurement.")
_TRAIN_CALLS = flags.DEFINE_integer("train_calls", 1, "Timed calls of the train step (after compiling).")
PARTS = ("physics", "env", "train")
_PARTS = flags.DEFINE_list("parts", list(PARTS), "What to measure (each part compiles once: ~45 s on a GPU).")
_OUT = flags.DEFINE_string("out", "bench.json", "JSON output path.")


def _timed(fn, *args):
  """(compile seconds, run seconds, output) of an AOT-compiled jitted fn; the first run is a warm-up."""
  start = time.perf_counter()
  compiled = fn.lower(*args).compile()
  compile_s = time.perf_counter() - start
  jax.block_until_ready(compiled(*args))
  start = time.perf_counter()
  out = jax.block_until_ready(compiled(*args))
  return compile_s, time.perf_counter() - start, out


def bench_physics(env: t1.T1Env, state, steps: int) -> dict:
  """`state`: a batch of reset env states; their physics data are stepped."""
  step = jax.vmap(mjx.step, in_axes=(None, 0))
  run = jax.jit(lambda d: jax.lax.scan(lambda d, _: (step(env.mjx_model, d), None), d, None,
                                       length=env.n_substeps * steps)[0])
  compile_s, run_s, _ = _timed(run, state.data)
  num_envs = state.data.qpos.shape[0]
  return {"compile_s": compile_s, "run_s": run_s, "env_steps_per_s": num_envs * steps / run_s}


def bench_env(env: t1.T1Env, state, steps: int) -> dict:
  num_envs = state.data.qpos.shape[0]
  zeros = jnp.zeros((num_envs, env.action_size))
  one = lambda s, _: (jax.vmap(env.auto_reset)(jax.vmap(env.step)(s, zeros)), None)
  run = jax.jit(lambda s: jax.lax.scan(one, s, None, length=steps)[0])
  compile_s, run_s, _ = _timed(run, state)
  return {"compile_s": compile_s, "run_s": run_s, "env_steps_per_s": num_envs * steps / run_s}


def bench_train(cfg, calls: int) -> dict:
  built = train.setup(cfg)
  state = built.init_fn(jax.random.PRNGKey(cfg.seed))
  start = time.perf_counter()
  compiled = built.call.lower(state).compile()
  compile_s = time.perf_counter() - start
  state, _ = jax.block_until_ready(compiled(state))  # first run: allocation and warm-up, not timed
  start = time.perf_counter()
  for _ in range(calls):
    state, _ = jax.block_until_ready(compiled(state))
  run_s = time.perf_counter() - start
  env_steps = calls * cfg.run.steps_per_call * cfg.num_envs * cfg.ppo.unroll_length
  return {"compile_s": compile_s, "run_s": run_s, "env_steps_per_s": env_steps / run_s}


def bench(cfg, num_envs: int, steps: int, train_calls: int, parts=PARTS) -> dict:
  unknown = sorted(set(parts) - set(PARTS))
  if unknown:
    raise ValueError(f"Unknown --parts {unknown}; choose from {PARTS}")
  cfg = cfg.copy_and_resolve_references()
  cfg.num_envs = num_envs
  env = t1.T1Env(cfg.env, cfg.reward, cfg.perturb)
  state = None  # reset once: its compile serves both the physics and the env part
  if {"physics", "env"} & set(parts):
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
  measure = {"physics": lambda: bench_physics(env, state, steps), "env": lambda: bench_env(env, state, steps),
             "train": lambda: bench_train(cfg, train_calls)}
  return {"num_envs": num_envs, **{part: measure[part]() for part in PARTS if part in parts}}


def table(results: list) -> str:
  lines = [f"{'num_envs':>9} {'part':>8} {'env steps/s':>14} {'compile s':>10}"]
  for r in results:
    for part in (p for p in PARTS if p in r):
      lines.append(f"{r['num_envs']:>9} {part:>8} {r[part]['env_steps_per_s']:>14.1f} {r[part]['compile_s']:>10.1f}")
  return "\n".join(lines)


def main(argv):
  del argv
  logging.set_verbosity(logging.WARNING)
  results = [bench(_CONFIG.value, int(n), _STEPS.value, _TRAIN_CALLS.value, _PARTS.value) for n in _NUM_ENVS.value]
  report = {
      "device": jax.devices()[0].device_kind, "platform": jax.default_backend(), "num_devices": jax.device_count(),
      "jax_version": jax.__version__, "config": next((a for a in sys.argv if a.startswith("--config=")), None),
      "overrides": [a for a in sys.argv[1:] if a.startswith("--config.")], "steps": _STEPS.value,
      "results": results}
  print(table(results))
  with open(_OUT.value, "w") as f:
    json.dump(report, f, indent=2)
  print(f"wrote {_OUT.value}")


if __name__ == "__main__":
  app.run(main)
