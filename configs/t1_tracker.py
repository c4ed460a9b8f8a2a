"""MORL, stage 3 without the critic warm-up (`configs/t1_track_no_warmup.py`) and with pushes as strong at zero
command as while walking.

`policies/t1_morl_tracker.npz` is this run (docs/RESULTS.md, fifty-ninth session; the main policy `t1_morl.npz` from
the sixtieth session to the seventieth). MJX: +0.81 m/s against 20 N at w_c = 2 (`t1_morl_no_warmup.npz`: +0.76),
+0.79 with its heading held; below its baseline, trained alike (`configs/t1_baseline_tracker.py`), against 60-80 N
pushes at zero command (MORL-f 65 / 29 / 6 %, the baseline 94 / 56 / 25 %). Run it from the project root.
"""
import ml_collections

from configs import t1_track_no_warmup


def get_config() -> ml_collections.ConfigDict:
  c = t1_track_no_warmup.get_config()
  c.perturb.still_push_scale = 1.0
  return c
