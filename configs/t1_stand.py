"""MORL, a stage 3 tried: the shipped stage-2 policy fine-tuned to stand still at zero command while nothing
pulls it. Its one run (58.8 M env steps) half stands and walks slower, so it is not shipped (docs/RESULTS.md,
forty-third session).

Stage 2's recipe (`configs/t1_finetune.py`) with the stand cue on: with a zero command and |k F| below
`reward.stand_below`, feet_swing pays nothing and feet_stance pays for both feet on the ground. The gait clock
keeps running (env.stand_when_still=False), so a pull or a push still finds the stepping skill; the policy must
tell the two apart from what its encoder senses. Zero commands are drawn three times as often as in stage 2.
Run it from the project root.
"""
import ml_collections

from configs import t1_finetune


def get_config() -> ml_collections.ConfigDict:
  c = t1_finetune.get_config()
  c.num_timesteps = 60_000_000
  # About the noise the seed ended with (stage 2: 0.19). At the default 0.5 the first ~40 M env steps go to
  # shrinking it again, and the seed's gait degrades meanwhile (docs/RESULTS.md, forty-third session).
  c.network.init_noise_std = 0.2
  c.run.init_policy = "policies/t1_morl.npz"
  c.env.still_probability = 0.3
  c.reward.stand_below = 0.1  # m/s: forces under 3.3 N (k = 0.03 m/s per N)
  c.reward.scales.feet_stance = 1.0  # about feet_swing's best rate (3 x 0.4 of the time)
  return c
