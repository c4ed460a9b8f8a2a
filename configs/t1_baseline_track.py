"""The baseline, stage 2: the baseline of `configs/t1_baseline.py` trained on with the main policy's stage 3.

`policies/t1_baseline.npz` is this run (docs/RESULTS.md, seventy-first session; it stopped at 74.1 M of the 80 M env
steps, the call's time limit), the baseline to compare with the main policy `policies/t1_morl.npz`: the same stage,
pushes 2.5 times as strong at zero command included, without the force objective. Against 60–80 N pushes at zero
command it is above the main policy's MORL-c and -f at 70 and 80 N and its MORL-m at 80 N. It tracks better than the
main policy at w_c = 2 and complies with nothing. Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.env.mode = "baseline"
  c.run.init_policy = "policies/t1_baseline_stage1.npz"
  return c
