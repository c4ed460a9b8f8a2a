"""The paper's baseline: velocity tracking + regularization only, w = (2, 0, 1); forces act as disturbances.

Stage 1 of the shipped baseline: `policies/t1_baseline_stage1.npz` is this run (docs/RESULTS.md, fortieth session),
and `configs/t1_baseline_track.py` trains it on into `policies/t1_baseline.npz`.
"""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  c.env.mode = "baseline"
  return c
