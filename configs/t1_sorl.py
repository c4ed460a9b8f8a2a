"""The ablation: single-objective RL with the fixed weights w = (1, 1, 1), same budget and networks as MORL."""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  c.env.mode = "sorl"
  return c
