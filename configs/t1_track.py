"""MORL, stage 3: the stage-2 policy trained on with a sharper tracking kernel (σ = 0.10) and pushes at zero
command 2.5 times as strong as while walking.

The main policy `policies/t1_morl.npz` is this run (docs/RESULTS.md, seventieth session). Against 60–80 N pushes at
zero command it is above the baseline trained with even pushes (`policies/t1_baseline_tracker.npz`) for MORL-c, -m
and -f at every force (GPU, 200 paired trials a cell), as was the same config with seed 1, and below the baseline
trained with this stage (`policies/t1_baseline.npz`): MORL-c and -f at 70 and 80 N, MORL-m at 80 N (seventy-first
session). It tracks +0.76 m/s against 20 N at w_c = 2 (MJX), 0.04 short of the target; the same stage with pushes
as strong at zero command as while walking, `configs/t1_tracker.py`, tracks +0.81 and is below its baseline trained
alike against those pushes. It complies from 10 N and comes to rest within 1.06 s in all 24 release trials. Like its
seed it steps in place at zero command rather than stand. From another run's stage 2 (+0.71 m/s), this stage gave
tracking back with seeds 0 and 1 (+0.53, +0.58; eighty-second and eighty-fourth sessions): the shipped run's gain is
not the rule. Without the entropy bonus, with zero commands a fifth of the time, with half the KL target or with
stage 2's σ = 0.15, seed 0 from that stage 2 ended at +0.57 to +0.64 (eighty-fifth session), and the two best of
those together at +0.59 to +0.68 (eighty-sixth session). Stage 2 run on instead tracked +0.74 but survived 2-14 % of
the 80 N pushes, as its start did: the robustness is this stage's. Tracking is not traded slowly: it falls to
about 0 m/s by 20 M env steps and comes back, while the robustness is mostly there by then (eighty-seventh
session); holding the actor for the critic's first 20 train steps (`ppo.critic_warmup_steps`) made the fall
shallower, +0.14 instead of −0.01 m/s at 19.7 M (eighty-eighth); 40 such steps ended at +0.83 / +0.73 / +0.82 /
+0.78 m/s with seeds 0–3, but along the start direction at +0.74 / +0.73 / +0.51 / +0.48, turning away from the
pull, where this stage makes +0.65 (the main policy; −0.36 rad of turn) and +0.72 / +0.60 with seeds 2 and 3
(eighty-ninth and ninetieth sessions), so this stage keeps none. A yaw term weighed 2.0 (`reward.yaw_tracking_weight`)
stopped it walking, one of width 0.025 (`reward.yaw_tracking_sigma`) still turned (ninety-first session), and so
did training pulls held in the heading frame (`perturb.force_follows_heading`, ninety-second). Run it from the
project root.
"""
import ml_collections

from configs import t1_finetune


def get_config() -> ml_collections.ConfigDict:
  c = t1_finetune.get_config()
  c.run.init_policy = "policies/t1_morl_stage2.npz"
  c.run.stop_at_env_steps = 80_000_000
  # Stage 2's 0.15 ended 0.07 m/s short of the target; re-scoring its gaits found the pull toward the commanded
  # speed grows as σ shrinks (docs/RESULTS.md, seventeenth session). It sharpens a policy that already walks: σ = 0.15
  # from the start of stage 1 learnt far slower (fifty-eighth session), a sharp kernel paying little far from the
  # command.
  c.reward.tracking_sigma = 0.10
  # About the noise the seed ended with, as in configs/t1_stand.py. From the default 0.5 the variant wandered at up
  # to 0.38 m/s at zero command and w_c = 2 (fifty-eighth session).
  c.network.init_noise_std = 0.2
  # Zero commands half the time: with 0.1 (72.9 M env steps), 0.3 and 0.5, 22, 23 and 24 of the 24 release trials came
  # to rest within 1.5 s, tracking +0.79, +0.81 and +0.81 m/s against 20 N at w_c = 2 (fifty-ninth session).
  c.env.still_probability = 0.5
  # Up to 1.5 m/s where the command is zero, 0.6 while walking: the robustness test pushes a robot commanded to stand.
  # 1.5 m/s everywhere, in t1_stand's recipe, took tracking to +0.37 m/s; 2.0 here was level with the baseline for
  # MORL-c and -f at 80 N (seventieth session).
  c.perturb.still_push_scale = 2.5
  return c
