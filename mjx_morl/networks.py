"""Encoder-decoder actor and asymmetric critic, built from Brax's MLP and running statistics.

  encoder:  o_H (T stacked actor frames, normalized)          -> z_t   [latent]
  decoder:  z_t                                               -> o^p_t [14] (normalized privileged obs)
  actor:    (o_t, z_t)  (o_t holds the preference w_t)        -> mean of a Gaussian over 12 joint actions
  critic:   (o_t, o^p_t)                                      -> value [1] or [3] (one head per objective)

At deployment only the normalizer, encoder and actor are needed (see export.py / inference.py).
"""
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
from brax.training import networks as brax_networks
from brax.training.acme import running_statistics, specs
from flax import struct

ACTIVATIONS = {"elu": nn.elu, "relu": nn.relu, "swish": nn.swish, "tanh": nn.tanh}


@struct.dataclass
class PolicyParams:
  """Everything a forward pass needs: normalizer and the four networks' parameters."""
  normalizer: running_statistics.RunningStatisticsState  # over the obs dict {actor, history, privileged}
  encoder: dict
  decoder: dict
  actor: dict
  log_std: jax.Array  # [12] state-independent exploration noise
  critic: dict


class Networks(NamedTuple):
  encoder: nn.Module
  decoder: nn.Module
  actor: nn.Module
  critic: nn.Module
  latent_size: int
  init_log_std: float


def make_networks(cfg, observation_size: dict, action_size: int, num_objectives: int) -> Networks:
  """Builds the four MLPs from the `network` config section."""
  if cfg.activation not in ACTIVATIONS:
    raise ValueError(f"Unknown network.activation {cfg.activation!r}; choose one of {sorted(ACTIVATIONS)}")
  act = ACTIVATIONS[cfg.activation]
  mlp = lambda hidden, out: brax_networks.MLP(layer_sizes=tuple(hidden) + (out,), activation=act)
  return Networks(
      encoder=mlp(cfg.encoder_hidden, cfg.latent_size),
      decoder=mlp(cfg.decoder_hidden, observation_size["privileged"]),
      actor=mlp(cfg.actor_hidden, action_size),
      critic=mlp(cfg.critic_hidden, num_objectives if cfg.vector_critic else 1),
      latent_size=cfg.latent_size,
      init_log_std=float(jnp.log(cfg.init_noise_std)),
  )


def init_params(nets: Networks, rng: jax.Array, observation_size: dict, action_size: int) -> PolicyParams:
  keys = jax.random.split(rng, 4)
  zeros = lambda n: jnp.zeros((1, n))
  spec = {k: specs.Array((n,), jnp.float32) for k, n in observation_size.items()}
  return PolicyParams(
      normalizer=running_statistics.init_state(spec),
      encoder=nets.encoder.init(keys[0], zeros(observation_size["history"])),
      decoder=nets.decoder.init(keys[1], zeros(nets.latent_size)),
      actor=nets.actor.init(keys[2], zeros(observation_size["actor"] + nets.latent_size)),
      log_std=jnp.full((action_size,), nets.init_log_std, jnp.float32),
      critic=nets.critic.init(keys[3], zeros(observation_size["actor"] + observation_size["privileged"])),
  )


def normalize(params: PolicyParams, obs: dict) -> dict:
  return running_statistics.normalize(obs, params.normalizer)


def encode(nets: Networks, params: PolicyParams, norm_obs: dict) -> jax.Array:
  """z_t [..., latent] from the normalized history."""
  return nets.encoder.apply(params.encoder, norm_obs["history"])


def action_mean(nets: Networks, params: PolicyParams, norm_obs: dict, latent: jax.Array) -> jax.Array:
  return nets.actor.apply(params.actor, jnp.concatenate([norm_obs["actor"], latent], axis=-1))


def value(nets: Networks, params: PolicyParams, norm_obs: dict) -> jax.Array:
  """[..., K] values (K = 1 for the scalar critic)."""
  return nets.critic.apply(params.critic, jnp.concatenate([norm_obs["actor"], norm_obs["privileged"]], axis=-1))


def reconstruct(nets: Networks, params: PolicyParams, latent: jax.Array) -> jax.Array:
  """ô^p [..., 14], in the normalized units of the privileged observation."""
  return nets.decoder.apply(params.decoder, latent)


def deterministic_action(nets: Networks, params: PolicyParams, obs: dict) -> jax.Array:
  """The deployed policy: the Gaussian's mean for raw (unnormalized) observations."""
  norm = normalize(params, obs)
  return action_mean(nets, params, norm, encode(nets, params, norm))
