"""The MuJoCo viewer with an exported policy walking in real time: the human-guidance scenario.

  python -m mjx_morl.play --policy=FILE.npz [--preference=wc,wf,wr] [--terrain=flat|rough] [--step_in_place]
      [--heading_hold=K]

Pull the robot with the viewer's mouse perturbation (double-click the trunk, then ctrl + right-drag): the
passive viewer writes that force into `xfrc_applied` at every `sync`. The keyboard changes the command and the
preference (see KEY_BINDINGS); when the robot falls it is put back in its home pose. The camera follows the
trunk, and while you pull, the force you apply is printed once a second (the paper measures the same force with a
dynamometer: ~10 N moves its MORL policy at w = (0, 2, 2)).
"""
import argparse
import os
import sys
import time
from typing import NamedTuple

import mujoco
import mujoco.viewer
import numpy as np

from mjx_morl import cli, robot, sim2sim
from mjx_morl.inference import HeadingHold, NumpyPolicy

# GLFW key codes, as the viewer's key_callback receives them.
KEYS = dict(up=265, down=264, left=263, right=262, w=ord("W"), s=ord("S"), a=ord("A"), d=ord("D"),
            q=ord("Q"), e=ord("E"), plus=ord("="), minus=ord("-"), keypad_plus=334, keypad_minus=333,
            space=ord(" "))
LINEAR_STEP, YAW_STEP, PREFERENCE_STEP = 0.1, 0.2, 0.25  # m/s, rad/s, w_c per key press
PULL_REPORT_S, PULL_THRESHOLD_N = 1.0, 0.5  # print the mouse pull at most this often, when at least this large
KEY_BINDINGS = """Keys (the viewer window must have focus):
  up / W, down / S      v_x  +/- 0.1 m/s
  left / A, right / D   v_y  +/- 0.1 m/s (left is +)
  Q / E                 w_z  +/- 0.2 rad/s (Q turns left)
  + (=) / -             w_c  +/- 0.25 (w_f = 2 - w_c): towards tracking / towards compliance
  space                 stop (command 0)
  mouse                 double-click the trunk, ctrl + right-drag to pull it (ctrl + left-drag: twist)
(W, S, A, D, Q, E also toggle viewer render flags; the arrow keys do not.)"""


class Controls(NamedTuple):
  command: tuple  # (v_x, v_y, w_z), heading frame
  preference: tuple  # (w_c, w_f, w_r), w_c + w_f = 2


# key -> (index into the command, step)
_COMMAND_KEYS = {
    "up": (0, LINEAR_STEP), "w": (0, LINEAR_STEP), "down": (0, -LINEAR_STEP), "s": (0, -LINEAR_STEP),
    "left": (1, LINEAR_STEP), "a": (1, LINEAR_STEP), "right": (1, -LINEAR_STEP), "d": (1, -LINEAR_STEP),
    "q": (2, YAW_STEP), "e": (2, -YAW_STEP)}
_PREFERENCE_KEYS = {"plus": PREFERENCE_STEP, "keypad_plus": PREFERENCE_STEP, "minus": -PREFERENCE_STEP,
                    "keypad_minus": -PREFERENCE_STEP}


def apply_key(controls: Controls, keycode: int, command_range: dict) -> Controls:
  """The controls after one key press; unbound keys change nothing.

  Args:
    controls: current command and preference.
    keycode: GLFW key code.
    command_range: {'v_x': (lo, hi), 'v_y': ..., 'w_z': ...} bounds of the command (the training ranges).
  """
  names = {code: name for name, code in KEYS.items()}
  key = names.get(keycode)
  if key == "space":
    return controls._replace(command=(0.0, 0.0, 0.0))
  if key in _COMMAND_KEYS:
    index, step = _COMMAND_KEYS[key]
    lo, hi = command_range[("v_x", "v_y", "w_z")[index]]
    command = list(controls.command)
    command[index] = float(np.clip(round(command[index] + step, 6), lo, hi))
    return controls._replace(command=tuple(command))
  if key in _PREFERENCE_KEYS:
    w_c = float(np.clip(controls.preference[0] + _PREFERENCE_KEYS[key], 0.0, 2.0))
    return controls._replace(preference=(w_c, 2.0 - w_c, controls.preference[2]))
  return controls


def describe(controls: Controls) -> str:
  (v_x, v_y, w_z), (w_c, w_f, w_r) = controls
  return (f"command (v_x {v_x:+.2f}, v_y {v_y:+.2f}, w_z {w_z:+.2f})  "
          f"preference (w_c {w_c:.2f}, w_f {w_f:.2f}, w_r {w_r:.2f})")


def describe_pull(force: np.ndarray, velocity: np.ndarray) -> str:
  """The user's pull (world force, N) and the robot's answer (heading-frame v_x, v_y, w_z)."""
  return (f"pull (F_x {force[0]:+.1f}, F_y {force[1]:+.1f}) N, |F_xy| {np.linalg.norm(force[:2]):.1f} N  ->  "
          f"velocity (v_x {velocity[0]:+.2f}, v_y {velocity[1]:+.2f}, w_z {velocity[2]:+.2f})")


def check_display(environ=os.environ, platform=sys.platform) -> None:
  """Fails with what to do instead when there is no screen to open the viewer on (GLFW only says it can't start)."""
  if platform.startswith("linux") and not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
    raise SystemExit("play opens a window, but DISPLAY is not set (no screen here). Run it on a desktop, under "
                     "`xvfb-run`, or render a video instead: python -m mjx_morl.sim2sim --policy=FILE.npz --video=out.mp4")


def play(policy: NumpyPolicy, preference, terrain: str, heading_hold: float = 0.0) -> None:
  """Runs until the viewer window closes; `heading_hold` > 0 puts a `HeadingHold` of that gain between the keys'
  command and the policy (it then resists a twist of the trunk too)."""
  check_display()
  model, data, ids = sim2sim.make_world(policy, terrain)
  command_range = policy.metadata["command_range"]
  state = {"controls": Controls(command=(0.0, 0.0, 0.0), preference=tuple(preference))}
  hold = HeadingHold.for_policy(policy, heading_hold) if heading_hold else None

  def on_key(keycode):  # the viewer's thread; one assignment, read once per control step
    controls = apply_key(state["controls"], keycode, command_range)
    if policy.trained_preference is not None and controls.preference != state["controls"].preference:
      print(f"this policy takes only the preference {policy.trained_preference}: w_c keys do nothing")
      controls = controls._replace(preference=state["controls"].preference)
    if controls != state["controls"]:
      state["controls"] = controls
      print(describe(controls))

  print(KEY_BINDINGS)
  print(describe(state["controls"]))
  policy.reset()
  last_report = 0.0
  with mujoco.viewer.launch_passive(model, data, key_callback=on_key) as viewer:
    sim2sim.track_trunk(viewer.cam, ids.trunk, elevation=-15.0)
    while viewer.is_running():
      start = time.perf_counter()
      controls = state["controls"]
      with viewer.lock():
        command = np.asarray(controls.command)
        if hold is not None:
          command = hold(command, sim2sim.heading_of(sim2sim.heading_velocity(data, ids)[1]))
        sim2sim.control_step(model, data, ids, policy, command, np.asarray(controls.preference))
        if sim2sim.trunk_height(model, data, ids) < policy.metadata["terminate_height"]:
          print("fell: back to the home pose")
          sim2sim.to_home(model, data)
          policy.reset()
          if hold is not None:
            hold.reset()
      viewer.sync()  # also applies the mouse perturbation to xfrc_applied for the next control step
      pull = data.xfrc_applied[:, :3].sum(axis=0)
      if np.linalg.norm(pull[:2]) >= PULL_THRESHOLD_N and start - last_report >= PULL_REPORT_S:
        print(describe_pull(pull, sim2sim.heading_velocity(data, ids)[0]))
        last_report = start
      time.sleep(max(0.0, policy.control_dt - (time.perf_counter() - start)))


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m mjx_morl.play", description=__doc__.splitlines()[0])
  parser.add_argument("--policy", required=True, help="exported policy (.npz from mjx_morl.export)")
  parser.add_argument("--preference", type=sim2sim.floats(3), default=None,
                      help="initial w_c,w_f,w_r (default 1,1,1; a baseline / SORL policy always gets its training one)")
  parser.add_argument("--terrain", choices=tuple(robot.SCENES), default="flat")
  parser.add_argument("--step_in_place", action="store_true",
                      help="run the gait clock at zero command too, so a pull can lead the robot (for a "
                           "policy trained standing; one trained stepping in place does so anyway)")
  parser.add_argument("--heading_hold", type=float, default=0.0,
                      help="hold the commanded heading: w_z += K * heading error, K in (rad/s)/rad (0: off)")
  args = parser.parse_args(argv)
  with cli.reporting_bad_input(parser):
    policy = NumpyPolicy.load(args.policy)
    if args.step_in_place:
      policy.stand_when_still = False
    play(policy, sim2sim.choose_preference(policy, args.preference), args.terrain, heading_hold=args.heading_hold)


if __name__ == "__main__":
  main()
