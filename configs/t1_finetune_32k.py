"""MORL, stage 2 at 32768 envs with an unroll of 6, from `policies/t1_morl_stage1_32k.npz`.

`policies/t1_morl_stage2_32k.npz` is this run (docs/RESULTS.md, eightieth session, H200): 140.2 M env steps at
631 k env steps/s. It tracks +0.71 m/s against 20 N at w_c = 2 as the 8192-env stage 2 does (+0.73, MJX), but yaws
at 0.67 rad/s against 1.07 and survives 60 N pushes at zero command in 9-30 % of trials against 99 %. Stage 3 at
32768 envs took its tracking to +0.36; `configs/t1_track.py` at 8192 envs from it is not run yet. Run it from the
project root.
"""
import ml_collections

from configs import t1_finetune


def get_config() -> ml_collections.ConfigDict:
  c = t1_finetune.get_config()
  c.num_envs = 32768
  c.ppo.unroll_length = 6
  c.run.init_policy = "policies/t1_morl_stage1_32k.npz"
  return c
