"""The baseline, stage 2: `policies/t1_baseline.npz` trained on with the tracking variant's stage (σ = 0.10).

`policies/t1_baseline_track.npz` is this run (docs/RESULTS.md, fifty-ninth session), the baseline to compare with
`policies/t1_morl_track.npz`: the shipped baseline tracks about as well as that variant at w_c = 2 (MJX, 1 m/s against
10 / 20 / 30 N: +0.87 / +0.80 / +0.78, the variant +0.87 / +0.81 / +0.74), this one better (+0.92 / +0.85 / +0.82),
and still no force up to 40 N moves it at 0.3 m/s. Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.env.mode = "baseline"
  c.run.init_policy = "policies/t1_baseline.npz"
  return c
