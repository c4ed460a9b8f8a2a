"""MORL, stage 3: stage 3's recipe with training pushes of 1.5 m/s and the delayed stand cue, for robustness.

`policies/t1_morl_robust.npz` is this run (docs/RESULTS.md, sixty-ninth session: seed 0). Against 60–80 N pushes
at zero command it is above the baseline at 70 and 80 N for MORL-c, -m and -f (200 paired trials, p < 0.001), and
so was the same config with seed 1; 100 % at 30–50 N. It pays in tracking (MJX: +0.37 m/s against 20 N at
w_c = 2, the main policy +0.81) and steps in place at w_c = 0 instead of standing. With 1.2 m/s pushes the same
recipe was level with the baseline over three seeds (sixty-seventh and sixty-eighth sessions) and tracked +0.52.
Run it from the project root.
"""
import ml_collections

from configs import t1_track


def get_config() -> ml_collections.ConfigDict:
  c = t1_track.get_config()
  c.num_timesteps = 140_000_000  # the schedule the shipped run followed
  # Where the shipped run's GPU call ended (train step 355), short of t1_track's 80 M.
  c.run.stop_at_env_steps = 69_795_840
  # Pushes while training are the lever for robustness while standing: 0.8 m/s lifted 60 N survival from 0–18 %
  # to 31–72 %, 1.2 m/s MORL-f to 90 % (docs/RESULTS.md, sixty-sixth session), and 1.5 m/s put every preference
  # above the baseline at 70 and 80 N in two seeds, where 1.2 m/s was level with it (sixty-ninth session).
  c.perturb.push_velocity = (1.5, 1.5)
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
