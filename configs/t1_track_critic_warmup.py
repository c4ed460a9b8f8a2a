"""MORL, stage 3 as `configs/t1_track.py`, its first 40 train steps (7.9 M env steps) training only the critic and
decoder: the variant that meets the tracking target.

`policies/t1_morl_critic_warmup.npz` is this run (docs/RESULTS.md, eighty-ninth session, H200, seed 0). It tracks
+0.83 m/s against 20 N at w_c = 2 (MJX; the main policy +0.76), rises with w_c in all six trade-off conditions,
complies from 12 N and comes to rest within 1.08 s, and is less robust than the main policy against 60–80 N pushes
at zero command (MORL-c 92 / 65 / 38 %, the main policy 98.5 / 90.5 / 53.5 %, the baseline 100 / 100 / 90 %). The
gain is one seed's: with seed 1 the same config tracked +0.73, and with 20 warm-up steps seed 0 tracked +0.78.
Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.ppo.critic_warmup_steps = 40
  return c
