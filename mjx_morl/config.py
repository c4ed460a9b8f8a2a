"""Config files as data: loading, validation, derived sizes, JSON round trip and the resume check.

A config file is a Python module with `get_config() -> ConfigDict` (see configs/). Configs are locked after
loading, so a misspelt key is an error rather than a silently ignored setting.
"""
import ast
import importlib.util
import json
import math
import os
import re
from dataclasses import dataclass

import ml_collections

from configs import t1 as t1_config

# What a stored config that predates one of these fields ran with: the value from before the field existed, where
# today's default in configs/t1.py is another. Every other missing field takes today's default, which kept the
# behaviour from before it.
BEFORE_FIELD = {
    "env.solver_iterations": 3, "env.ls_iterations": 5,  # the robot file's
    "env.stand_when_still": True,
    "perturb.force_warmup": 0.0,
}

# Fields that may change when a run is resumed: how long it runs and how the host loop logs and saves.
# Everything else changes what is computed, so a resume with another value would not continue the same run.
RESUMABLE = ("num_timesteps", "run.")

_OVERRIDE = re.compile(r"^--config\.([A-Za-z0-9_.]+)(=|$)")


@dataclass(frozen=True)
class Sizes:
  """Sizes derived from a config and a device count (see `derived_sizes`)."""
  num_devices: int
  envs_per_device: int
  env_steps_per_train_step: int  # num_envs * unroll_length
  num_train_steps: int  # ceil(num_timesteps / env_steps_per_train_step): the schedule's length
  last_train_step: int  # where the run stops: num_train_steps, or earlier under run.stop_at_env_steps
  num_calls: int  # ceil(num_train_steps / run.steps_per_call)
  minibatch_size: int  # samples per gradient step
  gradient_steps_per_train_step: int


def load(path: str) -> ml_collections.ConfigDict:
  """Imports a config file and returns its locked `get_config()`."""
  spec = importlib.util.spec_from_file_location("_mjx_morl_config", os.path.abspath(path))
  if spec is None or not os.path.exists(path):
    raise FileNotFoundError(f"No config file at {path!r}")
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  cfg = module.get_config()
  cfg.lock()
  return cfg


def check_override_keys(cfg: ml_collections.ConfigDict, argv) -> None:
  """Raises ValueError naming the valid keys of the section when a `--config.a.b=v` flag names no field.

  `config_flags` itself only reports `AttributeError: 'b'`, which does not help to find the right name.
  """
  for arg in argv:
    match = _OVERRIDE.match(arg)
    if match is None:
      continue
    node, path = cfg, []
    for key in match.group(1).split("."):
      if not isinstance(node, ml_collections.ConfigDict) or key not in node:
        section = ".".join(path) or "<top level>"
        valid = sorted(node.keys()) if isinstance(node, ml_collections.ConfigDict) else []
        raise ValueError(f"Unknown config key {match.group(1)!r}: section {section} has no field {key!r}. "
                         f"Valid keys of {section}: {', '.join(valid)}. An override cannot add a key; a config file "
                         f"can.")
      node, path = node[key], path + [key]


def apply_overrides(cfg: ml_collections.ConfigDict, argv) -> ml_collections.ConfigDict:
  """A copy of `cfg` with each `--config.a.b=value` of `argv` set, for commands that load several config files.

  Values are Python literals (`8192`, `0.1`, `True`, `(1.5, 1.5)`) or else strings, as `config_flags` reads them.
  Raises ValueError for an argument that is no override, an unknown key or a value of the wrong type.
  """
  cfg = cfg.copy_and_resolve_references()
  check_override_keys(cfg, argv)
  for arg in argv:
    match = _OVERRIDE.match(arg)
    if match is None or not match.group(2):
      raise ValueError(f"{arg!r} is not a config override: write it as --config.<key>=<value>")
    text = arg.split("=", 1)[1]
    try:
      value = _tuples(ast.literal_eval(text))
    except (ValueError, SyntaxError):
      value = text
    *parents, field = match.group(1).split(".")
    node = cfg
    for key in parents:
      node = node[key]
    try:
      node[field] = value
    except TypeError as e:
      raise ValueError(f"{arg}: {e}") from None
  return cfg


def validate(cfg: ml_collections.ConfigDict, num_devices: int) -> None:
  """Raises ValueError saying what to change when sizes do not divide or values are out of range."""
  p = cfg.ppo
  errors = []
  if cfg.num_envs < 1 or p.unroll_length < 1 or p.num_minibatches < 1 or p.num_updates_per_batch < 1:
    errors.append("num_envs, ppo.unroll_length, ppo.num_minibatches and ppo.num_updates_per_batch must be >= 1")
  elif cfg.num_envs % num_devices:
    errors.append(f"num_envs ({cfg.num_envs}) must be divisible by the number of devices ({num_devices}): "
                  f"set --config.num_envs to a multiple of {num_devices}, e.g. "
                  f"{num_devices * max(1, round(cfg.num_envs / num_devices))}")
  else:
    batch = cfg.num_envs * p.unroll_length
    if batch % p.num_minibatches:
      errors.append(f"num_envs * ppo.unroll_length ({cfg.num_envs} * {p.unroll_length} = {batch}) must be divisible "
                    f"by ppo.num_minibatches ({p.num_minibatches}): change --config.ppo.num_minibatches to a "
                    f"divisor of {batch}, or num_envs / ppo.unroll_length")
    elif (batch // p.num_minibatches) % num_devices:
      errors.append(f"the minibatch ({batch // p.num_minibatches} samples) must split evenly over {num_devices} "
                    f"devices: change --config.ppo.num_minibatches or --config.num_envs")
  if p.learning_rate <= 0 or p.value_learning_rate <= 0:
    errors.append(f"ppo.learning_rate and ppo.value_learning_rate must be > 0, got {p.learning_rate} and "
                  f"{p.value_learning_rate}")
  if p.critic_warmup_steps < 0:
    errors.append(f"ppo.critic_warmup_steps must be >= 0, got {p.critic_warmup_steps}")
  if p.lr_schedule not in ("fixed", "adaptive_kl"):
    errors.append(f"ppo.lr_schedule must be 'fixed' or 'adaptive_kl', got {p.lr_schedule!r}")
  if cfg.reward.only_positive and cfg.network.vector_critic:
    errors.append("reward.only_positive clips the scalar reward, which the vector critic never forms: set "
                  "--config.reward.only_positive=False with --config.network.vector_critic=True")
  if cfg.reward.signed_when_still and not cfg.reward.only_positive:
    errors.append("reward.signed_when_still leaves the only_positive clip off at zero command, but the clip is off "
                  "everywhere: set --config.reward.only_positive=True or --config.reward.signed_when_still=False")
  if cfg.num_timesteps < 1:
    errors.append(f"num_timesteps must be >= 1, got {cfg.num_timesteps}")
  if cfg.run.stop_at_env_steps < 0:
    errors.append(f"run.stop_at_env_steps must be >= 0 (0: the whole schedule), got {cfg.run.stop_at_env_steps}")
  if cfg.run.steps_per_call < 1 or cfg.run.checkpoint_every < 1 or cfg.run.keep_checkpoints < 1:
    errors.append("run.steps_per_call, run.checkpoint_every and run.keep_checkpoints must be >= 1")
  if errors:
    raise ValueError("Invalid config:\n  " + "\n  ".join(errors))


def derived_sizes(cfg: ml_collections.ConfigDict, num_devices: int) -> Sizes:
  """All sizes that follow from the config; reads `cfg` and never writes to it."""
  validate(cfg, num_devices)
  p = cfg.ppo
  per_step = cfg.num_envs * p.unroll_length
  num_train_steps = math.ceil(cfg.num_timesteps / per_step)
  stop = cfg.run.stop_at_env_steps
  return Sizes(
      num_devices=num_devices, envs_per_device=cfg.num_envs // num_devices, env_steps_per_train_step=per_step,
      num_train_steps=num_train_steps,
      last_train_step=min(num_train_steps, math.ceil(stop / per_step)) if stop else num_train_steps,
      num_calls=math.ceil(num_train_steps / cfg.run.steps_per_call),
      minibatch_size=per_step // p.num_minibatches,
      gradient_steps_per_train_step=p.num_minibatches * p.num_updates_per_batch)


def to_json(cfg: ml_collections.ConfigDict) -> str:
  return cfg.to_json(sort_keys=True, indent=2)


def from_json(text: str) -> ml_collections.ConfigDict:
  """The locked config of `to_json`'s output; JSON lists come back as the tuples the config files use.

  A config stored before a field was added to `configs/t1.py` gets that field's value from `BEFORE_FIELD`, else
  its default there (a reward term: scale 0), so older checkpoints and exports still load and run as they were
  trained.
  """
  stored = _tuples(json.loads(text))
  for key, value in BEFORE_FIELD.items():
    section, field = key.split(".")
    if isinstance(stored.get(section), dict):
      stored[section].setdefault(field, value)
  cfg = ml_collections.ConfigDict(_with_defaults(stored, t1_config.get_config().to_dict()))
  cfg.lock()
  return cfg


def _with_defaults(stored: dict, defaults: dict) -> dict:
  out = dict(stored)
  for key, value in defaults.items():
    if key not in out:
      out[key] = value
    elif isinstance(value, dict) and isinstance(out[key], dict):
      # A reward term the run had no scale for was never computed: scale 0, not today's default.
      out[key] = {**dict.fromkeys(value, 0.0), **out[key]} if key == "scales" else _with_defaults(out[key], value)
  return out


def _tuples(node):
  if isinstance(node, dict):
    return {k: _tuples(v) for k, v in node.items()}
  if isinstance(node, list):
    return tuple(_tuples(v) for v in node)
  return node


def _flat(node, prefix=""):
  if isinstance(node, dict):
    out = {}
    for k, v in node.items():
      out.update(_flat(v, f"{prefix}{k}."))
    return out
  return {prefix[:-1]: node}


def incompatible_keys(saved: ml_collections.ConfigDict, current: ml_collections.ConfigDict) -> list:
  """Sorted keys whose values differ and that may not differ on resume (see RESUMABLE)."""
  a, b = _flat(json.loads(to_json(saved))), _flat(json.loads(to_json(current)))
  differ = [k for k in sorted(set(a) | set(b)) if a.get(k, "<missing>") != b.get(k, "<missing>")]
  return [k for k in differ if not any(k == r or (r.endswith(".") and k.startswith(r)) for r in RESUMABLE)]


def check_resumable(saved: ml_collections.ConfigDict, current: ml_collections.ConfigDict) -> None:
  keys = incompatible_keys(saved, current)
  if keys:
    a, b = _flat(json.loads(to_json(saved))), _flat(json.loads(to_json(current)))
    detail = "; ".join(f"{k}: checkpoint {a.get(k, '<missing>')!r} vs now {b.get(k, '<missing>')!r}" for k in keys)
    raise ValueError(f"The workdir holds a checkpoint of an incompatible config, refusing to resume. "
                     f"Differing keys: {detail}. Only {', '.join(RESUMABLE)}* may change on resume; use another "
                     f"--workdir or the checkpoint's values.")
