"""Orbax checkpoints of the whole `TrainState` plus the resolved config, under WORKDIR/checkpoints/<step>.

Each checkpoint holds three items: `params` (networks.PolicyParams, normalizer included), `state` (optimizer,
env states, RNG, counters, learning rate, curriculum) and `config` (the resolved config as JSON). `<step>` is
the number of train steps done. Splitting off `params` lets export / evaluation restore the policy without
building an env. With `run.checkpoint_env_states=False` the `state` item leaves out the env states: such a
checkpoint is a few MB, and resuming from it needs fresh env states (`restore(..., fresh_env_state=...)`).
"""
import dataclasses
import os
from typing import Callable

import jax
import numpy as np
import orbax.checkpoint as ocp

from mjx_morl import config as config_lib
from mjx_morl import networks, ppo, rewards
from mjx_morl.envs import t1

ITEMS = ("params", "state", "config")


class CheckpointError(RuntimeError):
  """A checkpoint is missing, unreadable or does not fit the current program."""


def directory(workdir: str) -> str:
  return os.path.join(os.path.abspath(workdir), "checkpoints")  # Orbax wants absolute paths


def manager(workdir: str, keep: int = 1) -> ocp.CheckpointManager:
  # max_to_keep removes the oldest only after a newer save has finished, so the last good one stays.
  options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, enable_async_checkpointing=False)
  return ocp.CheckpointManager(directory(workdir), options=options, item_names=ITEMS)


def latest_step(workdir: str) -> int | None:
  if not os.path.isdir(directory(workdir)):
    return None
  return manager(workdir).latest_step()


def _split(state: ppo.TrainState):
  rest = {f.name: getattr(state, f.name) for f in dataclasses.fields(state) if f.name != "params"}
  return state.params, rest


def _flat(tree) -> dict:
  """{path: leaf} without zero-size leaves, which Orbax cannot save (e.g. mjx.Data.act of a model with no
  activations); `_unflat` rebuilds them from the template."""
  leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
  return {_name(path): x for path, x in leaves if np.prod(x.shape) > 0}


def _unflat(flat: dict, template, sharding):
  paths, treedef = jax.tree_util.tree_flatten_with_path(template)
  shardings = jax.tree.leaves(sharding)
  leaves = [flat[_name(p)] if _name(p) in flat else jax.device_put(np.zeros(x.shape, x.dtype), s)
            for (p, x), s in zip(paths, shardings)]
  return jax.tree.unflatten(treedef, leaves)


def _name(path) -> str:
  return jax.tree_util.keystr(path).replace("'", "").replace("[", ".").replace("]", "").strip(".")


def holds_env_states(cfg) -> bool:
  """Whether checkpoints written under `cfg` (e.g. the one `load_config` returns) hold the env states."""
  return bool(cfg.run.get("checkpoint_env_states", True))


def save(workdir: str, state: ppo.TrainState, cfg, keep: int) -> int:
  """Saves the train state (blocking; env states only if `holds_env_states(cfg)`) and returns its step."""
  step = int(jax.device_get(state.iteration))
  params, rest = _split(state)
  if not holds_env_states(cfg):
    del rest["env_state"]
  mngr = manager(workdir, keep)
  mngr.save(step, args=ocp.args.Composite(
      params=ocp.args.StandardSave(_flat(params)), state=ocp.args.StandardSave(_flat(rest)),
      config=ocp.args.JsonSave(config_lib.to_json(cfg))), force=True)
  mngr.wait_until_finished()
  mngr.close()
  return step


def load_config(workdir: str, step: int | None = None):
  """The resolved config stored with a checkpoint (latest when step is None)."""
  mngr, step = _open(workdir, step)
  try:
    text = mngr.restore(step, args=ocp.args.Composite(config=ocp.args.JsonRestore()))["config"]
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(_unreadable(workdir, step, e)) from e
  return config_lib.from_json(text)


def restore(workdir: str, template: ppo.TrainState, sharding: ppo.TrainState, step: int | None = None,
            fresh_env_state: Callable[[], t1.EnvState] | None = None):
  """(TrainState, step) of a checkpoint, placed like `sharding`; `template` is its abstract shape.

  A checkpoint saved without env states takes them from `fresh_env_state()` (e.g. fresh resets), which it then
  needs; it is called once the rest has been read, so that a bad checkpoint fails before that work starts.
  """
  with_envs = holds_env_states(load_config(workdir, step))
  if not with_envs and fresh_env_state is None:
    raise CheckpointError(f"The checkpoint in {directory(workdir)} holds no env states "
                          f"(run.checkpoint_env_states=False); pass fresh_env_state to resume from it.")
  mngr, step = _open(workdir, step)
  params, rest = _split(_abstract(template, sharding))
  if not with_envs:
    del rest["env_state"]
  try:
    restored = mngr.restore(step, args=ocp.args.Composite(
        params=ocp.args.StandardRestore(_flat(params)), state=ocp.args.StandardRestore(_flat(rest))))
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(_unreadable(workdir, step, e)) from e
  fresh = {} if with_envs else _flat({"env_state": fresh_env_state()})
  state = _unflat({**{f"params.{k}": v for k, v in restored["params"].items()},
                   **restored["state"], **fresh}, template, sharding)
  _check_like(state, template, workdir, step)
  return state, step


def restore_policy(workdir: str, step: int | None = None):
  """(config, networks.PolicyParams) of a checkpoint (latest when step is None), on the default device.

  Needs no env: the observation sizes follow from the stored config.
  """
  cfg = load_config(workdir, step)
  mngr, step = _open(workdir, step)
  obs_size = t1.observation_sizes(cfg.env.history_length)
  action_size, num_objectives = len(cfg.env.joint_names), len(rewards.OBJECTIVES)
  nets = networks.make_networks(cfg.network, obs_size, action_size, num_objectives)
  template = jax.eval_shape(lambda k: networks.init_params(nets, k, obs_size, action_size), jax.random.PRNGKey(0))
  device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
  abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device), template)
  try:
    flat = mngr.restore(step, args=ocp.args.Composite(params=ocp.args.StandardRestore(_flat(abstract))))["params"]
  except Exception as e:  # pylint: disable=broad-except
    raise CheckpointError(_unreadable(workdir, step, e)) from e
  params = _unflat(flat, template, jax.tree.map(lambda _: device, template))
  _check_like(params, template, workdir, step)
  return cfg, params


def _open(workdir: str, step: int | None):
  mngr = manager(workdir)
  steps = mngr.all_steps()
  if not steps:
    raise CheckpointError(f"No checkpoint in {directory(workdir)}")
  step = max(steps) if step is None else step
  if step not in steps:
    raise CheckpointError(f"No checkpoint {step} in {directory(workdir)}; there are {sorted(steps)}")
  return mngr, step


def _abstract(template, sharding):
  return jax.tree.map(lambda x, s: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=s), template, sharding)


def _check_like(tree, template, workdir, step):
  got = jax.tree.map(lambda x: (x.shape, str(x.dtype)), tree)
  want = jax.tree.map(lambda x: (x.shape, str(x.dtype)), template)
  if jax.tree.structure(got) != jax.tree.structure(want) or jax.tree.leaves(got) != jax.tree.leaves(want):
    raise CheckpointError(f"Checkpoint {step} in {directory(workdir)} does not match the current networks or "
                          f"env (shapes / dtypes differ); it was written by another config or version.")


def _unreadable(workdir, step, error):
  path = os.path.join(directory(workdir), str(step))
  return (f"Checkpoint {path} is corrupted or does not match this program ({type(error).__name__}: "
          f"{str(error)[:300]}). If only this checkpoint is damaged, delete its folder to resume from an earlier "
          f"one; if it was written by another version of mjx_morl (e.g. before the optimizer's parameter "
          f"groups), use a new --workdir (`mjx_morl.export` still reads its policy).")
