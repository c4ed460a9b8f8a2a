"""MORL, stage 3 as `configs/t1_track.py`, its first 40 train steps (7.9 M env steps) training only the critic and
decoder: the variant that meets the tracking target when its heading is held.

`policies/t1_morl_critic_warmup.npz` is this run (docs/RESULTS.md, eighty-ninth session, H200, seed 0). Alone it
tracks +0.83 m/s along its heading against 20 N at w_c = 2 but turns away from the pull, +0.74 along the start
direction (ninetieth session). Driven through `inference.HeadingHold` of gain 4 (`--heading_hold=4`) it makes +0.825
along its heading and +0.819 along the start direction (ninety-third session, MJX on an H100); the main policy so
driven +0.751 / +0.747, seeds 2 and 3 of this config +0.775 and +0.791 along the start direction. Alone it rises
with w_c in all six trade-off conditions, complies from 12 N, comes to rest within 1.08 s, and is less robust than
the main policy against 60–80 N pushes at zero command (MORL-c 92 / 65 / 38 %, the main policy 98.5 / 90.5 / 53.5 %,
the baseline 100 / 100 / 90 %). Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.ppo.critic_warmup_steps = 40
  return c
