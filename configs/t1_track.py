"""MORL, stage 3: the stage-2 policy trained on with a sharper tracking kernel (σ = 0.10), pushes at zero command
2.5 times as strong as while walking, and its first 40 train steps (7.9 M env steps) training only the critic and
decoder.

The main policy `policies/t1_morl.npz` is this run (docs/RESULTS.md, eighty-ninth session, H200, seed 0). Driven
through `inference.HeadingHold` of gain 4 (`--heading_hold=4`) it tracks +0.825 m/s along its heading and +0.819
along the start direction against 20 N at w_c = 2 (MJX, H100, ninety-third session); alone +0.834 / +0.743, as it
turns away from the pull. It rises with w_c in all six trade-off conditions, complies from 12 N, comes to rest
within 1.08 s of a release and survives every 30-50 N push; like its seed it steps in place at zero command.
The warm-up: over four seeds trained with and without it (ninety-third and ninety-fourth sessions, H100), it
tracked better with the heading held in every pair, +0.78 against +0.67 m/s on average, and survived 70-80 N
pushes at zero command less often as MORL-c (80 N: 45 against 66 %), as often as MORL-f; without it this stage
loses its tracking in its first 20 M env steps and wins part of it back (eighty-seventh session). Without the
warm-up it is `configs/t1_track_no_warmup.py`, the main policy until the ninety-fourth session. Run it from the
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
  # The seed's actor held still while the fresh critic fits it: from a fresh critic's noisy advantages the actor
  # first unlearns the tracking (docs/RESULTS.md, eighty-seventh to eighty-ninth and ninety-fourth sessions).
  c.ppo.critic_warmup_steps = 40
  return c
