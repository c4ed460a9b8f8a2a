"""The baseline, stage 2 with pushes as strong at zero command as while walking: the tracker variant's baseline.

`policies/t1_baseline_tracker.npz` is this run (docs/RESULTS.md, fifty-ninth session; `policies/t1_baseline.npz`
until the seventy-first), the baseline trained as `configs/t1_tracker.py` is. Against 60–80 N pushes at zero command
it is above the tracker and below the main policy, which trained with the stronger pushes. Run it from the project
root.
"""
import ml_collections

from configs import t1_baseline_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_baseline_track.get_config()
  c.perturb.still_push_scale = 1.0
  return c
