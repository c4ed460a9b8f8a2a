"""The baseline, stage 2: the baseline of `configs/t1_baseline.py` trained on with stage 3 of MORL without its
critic warm-up (`configs/t1_track_no_warmup.py`).

`policies/t1_baseline.npz` is this run (docs/RESULTS.md, seventy-first session; it stopped at 74.1 M of the 80 M env
steps, the call's time limit), the baseline to compare the MORL policies with: stage 3's pushes, 2.5 times as strong
at zero command, without the force objective. Against 60-80 N pushes at zero command it is above the main policy
`policies/t1_morl.npz` from 70 N (MORL-c from 60 N) and above the policy trained as it was,
`policies/t1_morl_no_warmup.npz`, for MORL-c and -f at 70 and 80 N and MORL-m at 80 N. It tracks at least as well as
both at w_c = 2 and complies with nothing. Trained with the main policy's critic warm-up too
(`--config.ppo.critic_warmup_steps=40`, seeds 0 and 1, ninety-fifth session) it tracks and survives alike (80 N: 88 and
84 %) and, seed 0, complies with nothing, so it is the baseline for both MORL stage-3 policies. Run it from the
project root.
"""
import ml_collections

from configs import t1_track_no_warmup


def get_config() -> ml_collections.ConfigDict:
  c = t1_track_no_warmup.get_config()
  c.env.mode = "baseline"
  c.run.init_policy = "policies/t1_baseline_stage1.npz"
  return c
