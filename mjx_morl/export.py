"""Export of a trained policy to one `.npz` file for `inference.NumpyPolicy`, and its way back to JAX.

  python -m mjx_morl.export --workdir=DIR --out=FILE.npz [--step=N]

The file holds the deployed part only (Fig. 2 of the paper): the encoder and actor weights, the normalizer of
the actor and history observations, and a JSON `metadata` string with what a deploy loop needs (joint order,
PD gains, torque limits, default pose, rates, action scaling, gait frequency, the force models' k and k_tau,
network shape) plus the whole training config and the exploration noise it ended with (`exploration_std`,
which a warm start resumes: mjx_morl/warm_start.py).
"""
import argparse
import json

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np

from mjx_morl import config as config_lib
from mjx_morl import cli, inference, networks, preferences, rewards
from mjx_morl.envs import t1


def _layer_arrays(name: str, module_params: dict) -> dict:
  layers = module_params["params"]
  return {f"{name}/{layer}/{p}": np.asarray(layers[layer][p], np.float32)
          for layer in layers for p in ("kernel", "bias")}


def _layer_sizes(module_params: dict) -> list:
  """[input, hidden..., output] from the kernels of a Brax MLP."""
  layers = module_params["params"]
  kernels = [layers[f"hidden_{i}"]["kernel"] for i in range(len(layers))]
  return [int(kernels[0].shape[0])] + [int(k.shape[1]) for k in kernels]


def metadata(config: ml_collections.ConfigDict, params: networks.PolicyParams) -> dict:
  """What a deploy loop needs besides the weights; joint arrays follow `config.env.joint_names`."""
  env = t1.T1Env(config.env, config.reward, config.perturb, evaluation=True)
  c = config.env
  return dict(
      format_version=inference.FORMAT_VERSION,
      joint_names=list(c.joint_names),
      kp=[float(x) for x in c.kp], kd=[float(x) for x in c.kd],
      torque_limit=np.asarray(env.torque_limit, np.float64).tolist(),
      default_joint_pos=np.asarray(env.default_pose, np.float64).tolist(),
      control_dt=float(c.ctrl_dt), sim_dt=float(c.sim_dt),
      action_scale=float(c.action_scale), action_clip=float(c.action_clip),
      history_length=int(c.history_length),
      gait_frequency=env.default_gait_frequency,
      stand_when_still=bool(c.stand_when_still),
      command_range=dict(v_x=list(c.command_lin_vel_x), v_y=list(c.command_lin_vel_y),
                         w_z=list(c.command_yaw_rate)),
      terminate_height=float(c.terminate_height),
      force_to_velocity=float(config.perturb.force_to_velocity),
      torque_to_yaw_rate=float(config.perturb.torque_to_yaw_rate),
      # None: preference-conditioned; else the only preference the policy has seen (baseline, SORL, fixed).
      trained_preference=preferences.constant(c.mode, c.fixed_preference),
      activation=config.network.activation,
      layer_sizes={name: _layer_sizes(getattr(params, name)) for name in inference.NETWORKS},
      exploration_std=np.exp(np.asarray(params.log_std, np.float64)).tolist(),
      actor_frame=[[name, n] for name, n in t1.ACTOR_FRAME],
      config=json.loads(config_lib.to_json(config)),
  )


def export_policy(config: ml_collections.ConfigDict, params: networks.PolicyParams, path) -> dict:
  """Writes the `.npz` export of `params` (trained under `config`) to `path`; returns its metadata.

  Raises:
    ValueError: non-finite weights or normalizer statistics (a diverged run is not exported).
  """
  arrays = {}
  for name in inference.NETWORKS:
    arrays.update(_layer_arrays(name, getattr(params, name)))
  for key in inference.NORMALIZED:
    arrays[f"normalizer/{key}/mean"] = np.asarray(params.normalizer.mean[key], np.float32)
    arrays[f"normalizer/{key}/std"] = np.asarray(params.normalizer.std[key], np.float32)
  bad = sorted(k for k, x in arrays.items() if not np.all(np.isfinite(x)))
  if bad:
    raise ValueError(f"Refusing to export non-finite parameters: {bad}")
  meta = metadata(config, params)
  with open(path, "wb") as f:  # a file object, so numpy writes `path` as given (no ".npz" appended)
    np.savez(f, metadata=np.asarray(json.dumps(meta)), **arrays)
  return meta


def load_params(path) -> tuple[ml_collections.ConfigDict, networks.PolicyParams]:
  """(config, params) of an export, for `networks.deterministic_action` in MJX (evaluation of an export).

  The decoder, critic and log_std are not exported as arrays: they come back as zeros of the stored config's
  shapes, and the privileged normalizer as the identity.
  """
  arrays, meta = inference.load_arrays(path)
  config = config_lib.from_json(json.dumps(meta["config"]))
  obs_size = t1.observation_sizes(config.env.history_length)
  action_size = len(config.env.joint_names)
  nets = networks.make_networks(config.network, obs_size, action_size, len(rewards.OBJECTIVES))
  template = networks.init_params(nets, jax.random.PRNGKey(0), obs_size, action_size)
  params = jax.tree.map(jnp.zeros_like, template).replace(normalizer=template.normalizer)
  return config, with_exported(params, arrays)


def with_exported(params: networks.PolicyParams, arrays: dict) -> networks.PolicyParams:
  """`params` with the encoder, actor and actor/history normalizer mean and std of an export's `arrays`.

  Raises:
    ValueError: an exported weight's shape differs from `params`'.
  """
  exported = lambda stat: {k: jnp.asarray(arrays[f"normalizer/{k}/{stat}"]) for k in inference.NORMALIZED}
  normalizer = params.normalizer.replace(mean={**params.normalizer.mean, **exported("mean")},
                                         std={**params.normalizer.std, **exported("std")})
  modules = {name: _module_params(arrays, name, getattr(params, name)) for name in inference.NETWORKS}
  return params.replace(normalizer=normalizer, **modules)


def _module_params(arrays: dict, name: str, template: dict) -> dict:
  """Network `name` of an export in the Brax layout {'params': {'hidden_i': {kernel, bias}}} of `template`."""
  layers = {}
  for layer, shapes in template["params"].items():
    layers[layer] = {}
    for p, like in shapes.items():
      x = arrays[f"{name}/{layer}/{p}"]
      if x.shape != like.shape:
        raise ValueError(f"{name}/{layer}/{p} has shape {x.shape}; the config builds {like.shape}")
      layers[layer][p] = jnp.asarray(x)
  return {"params": layers}


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m mjx_morl.export", description=__doc__.splitlines()[0])
  parser.add_argument("--workdir", required=True, help="training directory holding the checkpoints")
  parser.add_argument("--out", required=True, help="path of the .npz file to write")
  parser.add_argument("--step", type=int, default=None, help="checkpoint step to export (default: the latest)")
  args = parser.parse_args(argv)
  # checkpoint pulls in Orbax; only this command needs it, not the loaders above.
  from mjx_morl import checkpoint  # pylint: disable=import-outside-toplevel
  with cli.reporting_bad_input(parser, checkpoint.CheckpointError):
    config, params = checkpoint.restore_policy(args.workdir, step=args.step)
    meta = export_policy(config, params, args.out)
  print(f"Wrote {args.out}: encoder {meta['layer_sizes']['encoder']}, actor {meta['layer_sizes']['actor']}, "
        f"history {meta['history_length']} frames, {len(meta['joint_names'])} joints")


if __name__ == "__main__":
  main()
