"""The paper's baseline: velocity tracking + regularization only, w = (2, 0, 1); forces act as disturbances."""
import ml_collections

from configs import t1


def get_config() -> ml_collections.ConfigDict:
  c = t1.get_config()
  c.env.mode = "baseline"
  return c
