"""Sim-to-sim: an exported policy (`NumpyPolicy`) walking in plain MuJoCo (C, CPU) on the robots/booster_t1 scenes.

  python -m mjx_morl.sim2sim --policy=FILE.npz [--preference=wc,wf,wr] [--command=vx,vy,wz] [--force=fx,fy]
      [--torque=tz] [--seconds=S] [--terrain=flat|rough] [--video=out.mp4] [--step_in_place] [--heading_hold=K]

The loop is the env's without JAX or noise: the policy acts every control_dt on the trunk's gravity and gyro and
the joint encoders, the PD law runs at every physics step, and a constant world-frame force and yaw torque act
on the trunk (MuJoCo applies `xfrc_applied` at the body's CoM, as the env does). Neither this module nor
`inference` imports JAX.
"""
import argparse
import functools
import importlib
import os
import subprocess
import sys
import warnings

import mujoco
import numpy as np

from mjx_morl import cli, robot, start_frame
from mjx_morl.inference import HeadingHold, NumpyPolicy

GL_BACKENDS = ("egl", "osmesa")  # headless OpenGL, tried in this order unless MUJOCO_GL names one
ARROW_SCALE = 1.5  # m of arrow per m/s
ARROW_HEIGHT = 0.6  # m above the trunk origin, clear of the head
ARROW_COLORS = {"command": (0.1, 0.3, 1.0, 1.0), "force": (1.0, 0.1, 0.1, 1.0), "velocity": (1.0, 0.85, 0.0, 1.0)}


class RobotIndices:
  """Indices of the policy's joints and the trunk in a MuJoCo model."""

  def __init__(self, model: mujoco.MjModel, joint_names):
    robot.joint_qpos_indices(model, joint_names)  # checks names and order against the model's actuators
    joints = [model.joint(n) for n in joint_names]
    self.qpos = np.array([j.qposadr[0] for j in joints])
    self.qvel = np.array([j.dofadr[0] for j in joints])
    self.trunk = model.body(robot.TRUNK).id
    root = model.body_dofadr[self.trunk]  # the free joint: linear velocity (world), then angular (body frame)
    self.linear_velocity, self.angular_velocity = slice(root, root + 3), slice(root + 3, root + 6)
    self.foot_spheres = [np.array([model.geom(g).id for g in foot]) for foot in robot.FOOT_SPHERES]
    floor = model.geom(robot.FLOOR).id
    self.floor_group = np.zeros(mujoco.mjNGROUP, np.uint8)
    self.floor_group[model.geom_group[floor]] = 1


def sensors(data: mujoco.MjData, ids: RobotIndices) -> dict:
  """The policy's inputs, noiseless: joint encoders, trunk gyro (body frame) and projected gravity."""
  rot = data.xmat[ids.trunk].reshape(3, 3)
  return dict(joint_pos=data.qpos[ids.qpos], joint_vel=data.qvel[ids.qvel], gyro=data.qvel[ids.angular_velocity].copy(),
              gravity=rot.T @ np.array([0.0, 0.0, -1.0]))


def heading_velocity(data: mujoco.MjData, ids: RobotIndices) -> tuple[np.ndarray, np.ndarray]:
  """((v_x, v_y, w_z) of the trunk in the heading frame, world-to-heading rotation [3, 3]), as the env measures."""
  rot = data.xmat[ids.trunk].reshape(3, 3)
  yaw = np.arctan2(rot[1, 0], rot[0, 0])
  c, s = np.cos(yaw), np.sin(yaw)
  to_heading = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
  planar = (to_heading @ data.qvel[ids.linear_velocity])[:2]
  yaw_rate = (rot @ data.qvel[ids.angular_velocity])[2]
  return np.array([planar[0], planar[1], yaw_rate]), to_heading


def heading_of(to_heading: np.ndarray) -> float:
  """The trunk's heading (rad, world frame) from `heading_velocity`'s world-to-heading rotation."""
  return float(np.arctan2(to_heading[0, 1], to_heading[0, 0]))


def feet_down(data: mujoco.MjData, ids: RobotIndices) -> np.ndarray:
  """[2] bool: a sphere of the left / right foot touches something (the env's test)."""
  contact = data.contact  # the data.ncon active contacts
  close = contact.dist < robot.FOOT_CONTACT_DISTANCE
  return np.array([np.any(close & np.isin(contact.geom, spheres).any(axis=-1)) for spheres in ids.foot_spheres])


def trunk_height(model, data, ids: RobotIndices) -> float:
  """Height of the trunk origin above the ground below it (a ray against the floor geom only)."""
  geom = np.zeros(1, np.int32)
  origin = data.xpos[ids.trunk]
  distance = mujoco.mj_ray(model, data, origin, np.array([0.0, 0.0, -1.0]), ids.floor_group, 1, -1, geom)
  return float(distance) if distance >= 0 else float(origin[2])


def pd_torque(policy: NumpyPolicy, targets, joint_pos, joint_vel) -> np.ndarray:
  """tau = clip(kp (targets - q) - kd qdot, +-torque_limit): the law of training and of the robot."""
  tau = policy.kp * (targets - joint_pos) - policy.kd * joint_vel
  return np.clip(tau, -policy.torque_limit, policy.torque_limit)


def make_world(policy: NumpyPolicy, terrain: str) -> tuple[mujoco.MjModel, mujoco.MjData, RobotIndices]:
  """The scene at the policy's physics rate, the robot in its home keyframe."""
  if terrain not in robot.SCENES:
    raise ValueError(f"terrain must be one of {tuple(robot.SCENES)}, got {terrain!r}")
  model = robot.load_model(terrain)
  model.opt.timestep = policy.sim_dt
  data = mujoco.MjData(model)
  to_home(model, data)
  return model, data, RobotIndices(model, policy.joint_names)


def to_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
  """Puts the robot back in the `home` keyframe, standing on the ground."""
  mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
  mujoco.mj_forward(model, data)


def track_trunk(camera: mujoco.MjvCamera, trunk: int, elevation: float) -> None:
  """Makes `camera` follow the trunk from 3 m, looking from the front left."""
  camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
  camera.trackbodyid = trunk
  camera.distance, camera.azimuth, camera.elevation = 3.0, 135.0, elevation


def control_step(model, data, ids: RobotIndices, policy: NumpyPolicy, command, preference) -> None:
  """One policy step: act on the current sensors, then hold the targets for control_dt of PD + physics."""
  targets = policy.act(**sensors(data, ids), command=command, preference=preference)
  for _ in range(int(round(policy.control_dt / policy.sim_dt))):
    data.ctrl[:] = pd_torque(policy, targets, data.qpos[ids.qpos], data.qvel[ids.qvel])
    mujoco.mj_step(model, data)


def run(policy: NumpyPolicy, preference=(1.0, 1.0, 1.0), command=(0.0, 0.0, 0.0), force=(0.0, 0.0),
        torque_z: float = 0.0, seconds: float = 10.0, terrain: str = "flat", video=None,
        video_size=(640, 360), video_fps: float = 25.0, force_follows_heading: bool = False,
        heading_hold: float = 0.0) -> dict:
  """Runs one episode and measures it.

  Args:
    policy: the exported policy (reset here).
    preference: (w_c, w_f, w_r). command: (v_x, v_y, w_z), heading frame.
    force: (F_x, F_y) N, world frame, on the trunk CoM. torque_z: yaw torque, N m.
    force_follows_heading: hold the force in the trunk's heading frame instead, turned with the trunk at every
      policy step, so that turning away from it does not ease it.
    heading_hold: gain (rad/s per rad) of a `HeadingHold` between command and policy; 0 gives the command as is.
    seconds: episode length; it ends early when the robot falls.
    terrain: flat | rough. video: mp4 path, or None. video_size: (width, height) px.

  Returns:
    mean_velocity [3] (v_x, v_y, w_z) of the trunk in the heading frame over the second half of the episode
    (steady state); start_velocity [2]: its planar mean in the frame of the first step's heading (the world
    frame: the robot starts facing +x, along the command), what the ground sees when the robot turns;
    heading_change: rad turned from the first step to the last; force_velocity [3]: k F and k_tau tau_z in the
    heading frame over the same window (what full compliance would do); tracking_error and compliance_error [3]:
    |mean_velocity - command| and |mean_velocity - force_velocity|; both_feet_down: the fraction of policy steps
    of that window with both feet on the ground (1 for a robot standing still, about the double-support share for
    one stepping); fell, fall_time (s or None), seconds (simulated), min_height (m), video (path written, or None
    when no GL backend exists).
  """
  if seconds <= 0:
    raise ValueError(f"seconds must be > 0, got {seconds}")
  model, data, ids = make_world(policy, terrain)
  wrench = np.array([force[0], force[1], 0.0, 0.0, 0.0, torque_z], np.float64)
  command, preference = np.asarray(command, np.float64), np.asarray(preference, np.float64)
  fall_height = policy.metadata["terminate_height"]
  n_steps = int(round(seconds / policy.control_dt))
  recorder = _recorder(model, ids, video, video_size, video_fps, policy.control_dt)
  policy.reset()
  hold = HeadingHold.for_policy(policy, heading_hold) if heading_hold else None
  velocities, force_velocities, yaws, both_down, min_height, fall_time = [], [], [], [], np.inf, None
  _, to_heading = heading_velocity(data, ids)
  try:
    for step in range(n_steps):
      applied = wrench.copy()
      if force_follows_heading:
        applied[:3] = to_heading.T @ wrench[:3]
      data.xfrc_applied[ids.trunk] = applied
      held = command if hold is None else hold(command, heading_of(to_heading))
      control_step(model, data, ids, policy, held, preference)
      velocity, to_heading = heading_velocity(data, ids)
      force_velocity = np.array([*(policy.force_to_velocity * (to_heading @ applied[:3]))[:2],
                                 policy.torque_to_yaw_rate * torque_z])
      velocities.append(velocity)
      force_velocities.append(force_velocity)
      yaws.append(heading_of(to_heading))
      both_down.append(np.all(feet_down(data, ids)))
      if recorder is not None:
        recorder.maybe_add(step, data, _arrows(data, ids, to_heading, command, force_velocity))
      height = trunk_height(model, data, ids)
      min_height = min(min_height, height)
      if height < fall_height:
        fall_time = (step + 1) * policy.control_dt
        break
  finally:
    if recorder is not None:
      recorder.close()
  return _summary(velocities, force_velocities, yaws, both_down, command, fall_time, min_height, policy.control_dt,
                  video if recorder is not None else None)


def _summary(velocities, force_velocities, yaws, both_down, command, fall_time, min_height, dt, video) -> dict:
  window = slice(len(velocities) // 2, None)
  mean_velocity = np.mean(velocities[window], axis=0)
  force_velocity = np.mean(force_velocities[window], axis=0)
  turned, planar = start_frame.turn_and_velocity(np.asarray(velocities), np.asarray(yaws))
  return dict(
      mean_velocity=mean_velocity, start_velocity=planar[window].mean(axis=0), heading_change=float(turned[-1]),
      force_velocity=force_velocity,
      tracking_error=np.abs(mean_velocity - command), compliance_error=np.abs(mean_velocity - force_velocity),
      both_feet_down=float(np.mean(both_down[window])), fell=fall_time is not None, fall_time=fall_time,
      seconds=len(velocities) * dt, min_height=min_height,
      video=video)


def report(result: dict, command, force, torque_z, force_follows_heading: bool = False,
           heading_hold: float = 0.0) -> str:
  f = lambda v: "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"
  frame = "heading frame, turning with the trunk" if force_follows_heading else "world frame"
  lines = [
      f"simulated {result['seconds']:.2f} s; command {f(command)}, force {f(force)} N ({frame}), "
      f"torque_z {torque_z:+.2f} N m" + (f"; heading held, gain {heading_hold:g} (rad/s)/rad" if heading_hold else ""),
      f"mean velocity (v_x, v_y, w_z), heading frame: {f(result['mean_velocity'])}",
      f"mean velocity (v_x, v_y), start frame: {f(result['start_velocity'])}; heading turned "
      f"{result['heading_change']:+.2f} rad ({np.degrees(result['heading_change']):+.0f} deg) in all",
      f"tracking error   |v - command|: {f(result['tracking_error'])}",
      f"compliance error |v - k F|:     {f(result['compliance_error'])}  (k F = {f(result['force_velocity'])})",
      f"both feet on the ground {100 * result['both_feet_down']:.0f} % of the time",
      (f"FELL at {result['fall_time']:.2f} s" if result["fell"] else "did not fall")
      + f" (lowest trunk height {result['min_height']:.3f} m)",
  ]
  if result["video"]:
    lines.append(f"video: {result['video']}")
  return "\n".join(lines)


# ----------------------------------------------------------------------------------------------- video
@functools.lru_cache(maxsize=1)
def gl_backend() -> str | None:
  """The headless OpenGL backend to render with: MUJOCO_GL if it names one, else the first of GL_BACKENDS
  that opens a context in a fresh process (a failed backend can't be undone in this one), else None."""
  requested = os.environ.get("MUJOCO_GL", "").lower()
  candidates = (requested,) if requested in GL_BACKENDS else GL_BACKENDS
  for backend in candidates:
    probe = f"from mujoco.{backend} import GLContext\nc = GLContext(8, 8)\nc.make_current()\nc.free()"
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
      ok = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, timeout=60).returncode == 0
    except subprocess.TimeoutExpired:
      ok = False
    if ok:
      return backend
  return None


class Recorder:
  """Offscreen frames from a camera tracking the trunk, with arrow geoms added to the scene, into an mp4."""

  def __init__(self, model, ids: RobotIndices, path, size, fps, control_dt, backend):
    import imageio  # pylint: disable=import-outside-toplevel  (only videos need ffmpeg)
    width, height = size
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
      raise ValueError(f"video_size {size} exceeds the scene's offscreen buffer "
                       f"({model.vis.global_.offwidth}, {model.vis.global_.offheight})")
    self._gl = importlib.import_module(f"mujoco.{backend}").GLContext(width, height)
    self._gl.make_current()
    self._model, self._size = model, size
    self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
    self._scene = mujoco.MjvScene(model, maxgeom=2000)
    self._option, self._perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    self._camera = mujoco.MjvCamera()
    track_trunk(self._camera, ids.trunk, elevation=-30.0)
    self._every = max(1, int(round(1.0 / (fps * control_dt))))
    self._writer = imageio.get_writer(path, fps=1.0 / (self._every * control_dt), macro_block_size=2)

  def maybe_add(self, step, data, arrows):
    if step % self._every:
      return
    mujoco.mjv_updateScene(self._model, data, self._option, self._perturb, self._camera,
                           mujoco.mjtCatBit.mjCAT_ALL, self._scene)
    for start, end, rgba in arrows:
      _add_arrow(self._scene, start, end, rgba)
    viewport = mujoco.MjrRect(0, 0, *self._size)
    mujoco.mjr_render(viewport, self._scene, self._context)
    pixels = np.empty((self._size[1], self._size[0], 3), np.uint8)
    mujoco.mjr_readPixels(pixels, None, viewport, self._context)
    self._writer.append_data(np.flipud(pixels))  # OpenGL rows start at the bottom

  def close(self):
    self._writer.close()
    self._context.free()
    self._gl.free()


def _recorder(model, ids, path, size, fps, control_dt):
  if path is None:
    return None
  backend = gl_backend()
  if backend is None:
    warnings.warn(f"No headless OpenGL backend ({', '.join(GL_BACKENDS)}) works here: running without the "
                  f"video {path}. Install libegl1 (GPU or Mesa) or libosmesa6.")
    return None
  return Recorder(model, ids, path, size, fps, control_dt, backend)


def _arrows(data, ids: RobotIndices, to_heading, command, force_velocity):
  """(start, end, rgba) in the world, like the paper's Fig. 1: command, force (as k F) and trunk velocity."""
  start = data.xpos[ids.trunk] + np.array([0.0, 0.0, ARROW_HEIGHT])
  to_world = to_heading.T
  planar = lambda v: to_world @ np.array([v[0], v[1], 0.0])
  vectors = dict(command=planar(command), force=planar(force_velocity),
                 velocity=data.qvel[ids.linear_velocity] * np.array([1.0, 1.0, 0.0]))
  return [(start, start + ARROW_SCALE * v, ARROW_COLORS[k]) for k, v in vectors.items()]


def _add_arrow(scene: mujoco.MjvScene, start, end, rgba) -> None:
  if scene.ngeom >= scene.maxgeom or np.linalg.norm(end - start) < 1e-3:
    return
  geom = scene.geoms[scene.ngeom]
  mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                      np.asarray(rgba, np.float32))
  mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.03, np.asarray(start, np.float64),
                       np.asarray(end, np.float64))
  scene.ngeom += 1


# ------------------------------------------------------------------------------------------------- CLI
def floats(n: int):
  """An argparse type: n comma-separated floats."""
  def parse(text):
    values = tuple(float(x) for x in text.split(","))
    if len(values) != n:
      raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}")
    return values
  return parse


def choose_preference(policy: NumpyPolicy, asked, log=print) -> tuple:
  """`asked` (default (1, 1, 1)), except for a policy trained with one preference only, which gets that one."""
  if policy.trained_preference is None:
    return (1.0, 1.0, 1.0) if asked is None else tuple(asked)
  if asked is not None and tuple(asked) != policy.trained_preference:
    log(f"this policy was trained with the preference {policy.trained_preference} only (not preference-"
        f"conditioned); running it with that instead of {tuple(asked)}")
  return policy.trained_preference


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m mjx_morl.sim2sim", description=__doc__.splitlines()[0])
  parser.add_argument("--policy", required=True, help="exported policy (.npz from mjx_morl.export)")
  parser.add_argument("--preference", type=floats(3), default=None,
                      help="w_c,w_f,w_r (default 1,1,1; a baseline / SORL policy always gets its training one)")
  parser.add_argument("--command", type=floats(3), default=(0.0, 0.0, 0.0), help="v_x,v_y,w_z (heading frame)")
  parser.add_argument("--force", type=floats(2), default=(0.0, 0.0), help="F_x,F_y in N (world frame, trunk)")
  parser.add_argument("--force_follows_heading", action="store_true",
                      help="hold --force in the trunk's heading frame, turning with it (turning away cannot ease it)")
  parser.add_argument("--heading_hold", type=float, default=0.0,
                      help="hold the commanded heading: w_z += K * heading error, K in (rad/s)/rad (0: off)")
  parser.add_argument("--torque", type=float, default=0.0, help="yaw torque tau_z in N m")
  parser.add_argument("--seconds", type=float, default=10.0)
  parser.add_argument("--terrain", choices=tuple(robot.SCENES), default="flat")
  parser.add_argument("--video", default=None, help="mp4 path (offscreen rendering with EGL or OSMesa)")
  parser.add_argument("--step_in_place", action="store_true",
                      help="run the gait clock at zero command too, so a pull can lead the robot (for a "
                           "policy trained standing; one trained stepping in place does so anyway)")
  args = parser.parse_args(argv)
  with cli.reporting_bad_input(parser):
    policy = NumpyPolicy.load(args.policy)
    if args.step_in_place:
      policy.stand_when_still = False
    preference = choose_preference(policy, args.preference)
    result = run(policy, preference=preference, command=args.command, force=args.force, torque_z=args.torque,
                 seconds=args.seconds, terrain=args.terrain, video=args.video,
                 force_follows_heading=args.force_follows_heading, heading_hold=args.heading_hold)
  print(report(result, args.command, args.force, args.torque, args.force_follows_heading, args.heading_hold))
  return result


if __name__ == "__main__":
  main()
