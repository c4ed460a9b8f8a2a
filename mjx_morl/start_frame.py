"""Heading-frame velocities seen from the frame a trial started in (numpy; shared by `evaluate` and `sim2sim`).

Commands and the measured velocity are in the heading frame, pulls in the world frame: a robot that turns away from
a pull meets less of it along its heading, so the ground's view needs the turn.
"""
import numpy as np


def turn_and_velocity(velocity: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """Per step, the heading turned since the first step and the planar velocity in the first step's frame.

  Args:
    velocity: [T, ..., 3] (v_x, v_y, w_z) in the heading frame. yaw: [T, ...] heading (rad), wrapping allowed.

  Returns:
    turned [T, ...] rad (unwrapped, 0 at the first step); planar [T, ..., 2] (v_x, v_y) in the first step's frame.
  """
  turned = np.unwrap(yaw, axis=0) - yaw[:1]
  cos, sin = np.cos(turned), np.sin(turned)
  v_x, v_y = velocity[..., 0], velocity[..., 1]
  return turned, np.stack([cos * v_x - sin * v_y, sin * v_x + cos * v_y], axis=-1)
