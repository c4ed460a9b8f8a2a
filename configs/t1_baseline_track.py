"""The baseline, stage 2: `policies/t1_baseline.npz` trained on with the tracking variant's stage (σ = 0.10).

`policies/t1_baseline_track.npz` is this run (docs/RESULTS.md, fifty-eighth session), the baseline to compare with
`policies/t1_morl_track.npz`: the shipped baseline tracks less than that variant at w_c = 2 (MJX, 1 m/s against 20 N:
+0.80 against +0.83), this one more (+0.87), and still no force up to 40 N moves it at 0.3 m/s. Run it from
the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.env.mode = "baseline"
  c.run.init_policy = "policies/t1_baseline.npz"
  c.run.stop_at_env_steps = 64_000_000  # where the session's GPU time ran out (the MORL variant: 80 M)
  return c
