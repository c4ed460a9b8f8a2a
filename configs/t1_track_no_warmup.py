"""MORL, stage 3 as `configs/t1_track.py` without its critic warm-up: the actor learns from the first train step.

`policies/t1_morl_no_warmup.npz` is this run (docs/RESULTS.md, seventieth session, H200, seed 0; the main policy
from then to the ninety-fourth session). It tracks +0.76 m/s along its heading against 20 N at w_c = 2, +0.65 along
the start direction (MJX), +0.751 / +0.747 with its heading held (`--heading_hold=4`, H100): 0.05 short of the
target. It is the most robust MORL policy against 60-80 N pushes at zero command (MORL-c / -m / -f 98.5 / 100 /
100, 90.5 / 100 / 84 and 53.5 / 82.5 / 69.5 %, GPU, 200 paired trials), below the baseline trained with this stage
(`configs/t1_baseline_track.py`) at 70 and 80 N. Seeds 1-3 of this config, trained in the ninety-fourth session,
tracked +0.57 to +0.69 m/s with the hold. Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.ppo.critic_warmup_steps = 0
  return c
