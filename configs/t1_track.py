"""MORL, stage 3: the shipped stage-2 policy trained on with a sharper tracking kernel (σ = 0.10).

`policies/t1_morl_track.npz` is this run (docs/RESULTS.md, fifty-eighth session). It meets the tracking target that
its seed misses (MJX: +0.83 m/s against 20 N at w_c = 2, the seed +0.73) and still complies from 12 N, but at w_c = 2
and zero command it wanders at up to 0.38 m/s, so 19 of 24 release trials come to rest within 1.5 s (the seed: 24),
and `policies/t1_morl.npz` stays the main policy. Run it from the project root.
"""
import ml_collections

from configs import t1_finetune


def get_config() -> ml_collections.ConfigDict:
  c = t1_finetune.get_config()
  c.run.init_policy = "policies/t1_morl.npz"
  c.run.stop_at_env_steps = 80_000_000
  # Stage 2's 0.15 ended 0.07 m/s short of the target; re-scoring its gaits found the pull toward the commanded
  # speed grows as σ shrinks (docs/RESULTS.md, seventeenth session). It sharpens a policy that already walks: σ = 0.15
  # from the start of stage 1 learnt far slower (fifty-eighth session), a sharp kernel paying little far from the
  # command.
  c.reward.tracking_sigma = 0.10
  return c
