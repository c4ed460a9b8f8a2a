"""MORL, stage 1 at 32768 envs with an unroll of 6: the PPO iterations per env step of `configs/t1.py`'s 8192 x 24.

`policies/t1_morl_stage1_32k.npz` is this run (docs/RESULTS.md, eightieth session, H200): 245.0 M env steps at 630 k
env steps/s, 553 s with its compile (`mjx_morl.pipeline --stages=configs/t1_32k.py`). It tracks +0.35 m/s against
20 N at w_c = 2 (MJX; the 8192-env stage 1: +0.41). `configs/t1_finetune_32k.py` trains it on.
"""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  c.num_envs = 32768
  c.ppo.unroll_length = 6
  return c
