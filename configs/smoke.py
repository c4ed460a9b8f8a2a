"""The tiny CPU configuration of the tests and CI: the full pipeline, a few envs, a few steps."""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  c.num_envs = 4
  c.num_timesteps = 4 * 8 * 2  # two train steps
  c.env.terrain = "flat"
  c.env.history_length = 3
  c.network.update(dict(encoder_hidden=(16,), latent_size=4, decoder_hidden=(16,), actor_hidden=(16,),
                        critic_hidden=(16,)))
  c.ppo.update(dict(unroll_length=8, num_minibatches=2, num_updates_per_batch=2))
  c.run.update(dict(checkpoint_every=1, log_every=1))
  return c
