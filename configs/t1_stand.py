"""MORL, stage 3: the stage-2 policy fine-tuned to stand still at zero command while nothing pulls it.

`policies/t1_morl_stand.npz` is this run (docs/RESULTS.md, forty-fourth session). It stands on both feet in every
`evaluate --protocol=standing` trial, but tracks worse than its seed (MJX: +0.49 m/s against 20 N at w_c = 2, the
seed +0.73), complies from 14 N and survives 60 N pushes less often, so it is not the main policy
(`policies/t1_morl.npz`, `configs/t1_track.py`).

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
  c.num_timesteps = 120_000_000
  c.run.stop_at_env_steps = 113_049_600  # where the shipped run's time limit ended it (train step 575)
  # About the noise the seed ended with (stage 2: 0.19), which its export predates holding (mjx_morl/warm_start.py).
  # At the default 0.5 the first ~40 M env steps go to shrinking it again, and the seed's gait degrades meanwhile
  # (docs/RESULTS.md, forty-third session).
  c.network.init_noise_std = 0.2
  c.run.init_policy = "policies/t1_morl_stage2.npz"
  c.env.still_probability = 0.3
  c.reward.stand_below = 0.1  # m/s: forces under 3.3 N (k = 0.03 m/s per N)
  # 1.0 (about feet_swing's best rate, 3 x 0.4 of the time) only half stood after 59 M env steps; 3.0 stands.
  c.reward.scales.feet_stance = 3.0
  return c
