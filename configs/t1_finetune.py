"""MORL, stage 2: the stage-1 policy of `configs/t1.py` trained on at the last curriculum level throughout.

`policies/t1_morl_stage2.npz` is this run (docs/RESULTS.md, twenty-second session; the main policy until the
sixtieth); it seeds from `policies/t1_morl_stage1.npz`, the export of `configs/t1.py`'s run. Stage 3,
`configs/t1_track.py`, makes the main policy from it. Run it from the project root.
"""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  # The shipped run stopped at 140.2 M env steps. Its first call ran with 100 M, the sample count the warm start
  # gives the normalizer statistics (nothing else here depends on num_timesteps: the curriculum ranges are pinned).
  c.num_timesteps = 140_000_000
  c.run.stop_at_env_steps = 0  # the whole run
  c.run.init_policy = "policies/t1_morl_stage1.npz"
  # Sharper than Booster Gym's 0.25: walking at 1 m/s then pays more than the slower gait stage 1 settled in
  # (re-scored in docs/RESULTS.md, seventeenth session).
  c.reward.tracking_sigma = 0.15
  # The last curriculum level from the first step: full penalties, 20 N / 5 N m forces, 0.6 m/s pushes.
  c.reward.penalty_curriculum = (1.0, 0.0)
  c.perturb.force_warmup = 0.0
  c.perturb.force_range = (20.0, 20.0)
  c.perturb.torque_range = (5.0, 5.0)
  c.perturb.push_velocity = (0.6, 0.6)
  return c
