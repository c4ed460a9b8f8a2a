"""The baseline, stage 2: the baseline of `configs/t1_baseline.py` trained on with the main policy's stage 3.

`policies/t1_baseline.npz` is this run (docs/RESULTS.md, fifty-ninth session; shipped as `t1_baseline_track.npz`
until the sixtieth), the baseline to compare with the main policy `policies/t1_morl.npz`. It had the main policy's
stage 3 (`configs/t1_track.py`, σ = 0.10) as it was before the seventieth session, with pushes as strong at zero
command as while walking; a baseline with the stronger pushes at zero command has not been trained. Its seed
`policies/t1_baseline_stage1.npz` tracks about as well as the main policy at w_c = 2 (MJX, 1 m/s against 10 / 20 /
30 N: +0.87 / +0.80 / +0.78, the main policy +0.83 / +0.76 / +0.68), this one better (+0.92 / +0.85 / +0.82), and
still no force up to 40 N moves it at 0.3 m/s. Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.env.mode = "baseline"
  c.run.init_policy = "policies/t1_baseline_stage1.npz"
  c.perturb.still_push_scale = 1.0  # the shipped run's
  return c
