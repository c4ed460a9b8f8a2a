"""MORL, stage 3: stage 3's recipe with training pushes of 1.2 m/s and the delayed stand cue, for robustness.

`policies/t1_morl_robust.npz` is this run (docs/RESULTS.md, sixty-seventh session: c). Against 60–80 N pushes at zero
command it is the first policy not below the baseline at any of them, and above it at 70 N (MORL-m and -f, 200
paired trials); 100 % at 30–50 N for MORL-c, -m and -f. That was the seed's luck: over seeds 0-2 this config is
level with the baseline at 70 N and below it at 60 N for MORL-m and -f (sixty-eighth session). It tracks worse
than the main policy (MJX: +0.52 m/s against 20 N at w_c = 2, the main +0.81) and steps in place at w_c = 0
instead of standing. Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.num_timesteps = 140_000_000  # the schedule the shipped run followed; it stops at t1_track's 80 M
  # Pushes while training are the lever for robustness while standing: 0.8 m/s lifted 60 N survival from 0–18 %
  # to 31–72 %, 1.2 m/s MORL-f to 90 % (docs/RESULTS.md, sixty-sixth session).
  c.perturb.push_velocity = (1.2, 1.2)
  # The stand cue of configs/t1_stand.py, delayed by 1 s so a command dropping to zero does not pay a slow walker
  # (sixty-second and sixty-fifth sessions), with zero commands 20 % of the time rather than t1_track's 50 %.
  c.env.still_probability = 0.2
  c.reward.stand_below = 0.1
  c.reward.stand_delay_s = 1.0
  c.reward.scales.feet_stance = 3.0
  # Free to step for a second after each push, unpaid by feet_stance (sixty-sixth session).
  c.reward.stand_after_push_s = 1.0
  # feet_stance pays 1.4 times as much at w_f = 2: 0 left MORL-c and -m at 65–68 % against 60 N, this 90–94 %;
  # 0.5 made every preference stand and cost half the tracking (sixty-seventh session).
  c.reward.stance_gain_per_w_f = 0.2
  return c
