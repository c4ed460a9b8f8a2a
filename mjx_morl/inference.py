"""The deployed policy in numpy alone: normalizer, encoder and actor of an `export.py` file, plus the clocks.

This module imports numpy only, so it runs on the robot and in plain MuJoCo without JAX. `NumpyPolicy` keeps
what the env keeps between policy steps (history of actor frames, last action, gait phase) and reproduces the
env's actor frame (Table I of the paper, `envs/t1.py` `ACTOR_FRAME`) from raw sensor values, without noise.
"""
import json
import zipfile

import numpy as np

FORMAT_VERSION = 1
# Must equal envs/t1.py ACTOR_FRAME: the export writes the env's layout and `load` refuses any other.
ACTOR_FRAME = (
    ("preference", 3), ("command", 3), ("gravity", 3), ("angular_velocity", 3), ("gait_signal", 2),
    ("gait_frequency", 1), ("joint_pos", 12), ("joint_vel", 12), ("last_action", 12))
NETWORKS = ("encoder", "actor")  # the deployed networks; decoder and critic stay in the checkpoint
NORMALIZED = ("actor", "history")  # observation keys whose normalizer is exported
METADATA_KEYS = (
    "joint_names", "kp", "kd", "torque_limit", "default_joint_pos", "control_dt", "sim_dt", "action_scale",
    "action_clip", "history_length", "gait_frequency", "force_to_velocity", "torque_to_yaw_rate", "activation",
    "layer_sizes", "actor_frame", "terminate_height", "command_range")
PREFERENCE_TOLERANCE = 1e-3  # on w_c + w_f = 2
ACTIVATIONS = {
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "relu": lambda x: np.maximum(x, 0.0),
    "swish": lambda x: x / (1.0 + np.exp(-x)),
    "tanh": np.tanh,
}


def load_arrays(path) -> tuple[dict, dict]:
  """Reads an export: ({npz key: array}, metadata dict). Raises ValueError for anything but a valid export.

  Keys: `<network>/hidden_<i>/{kernel,bias}` for the encoder and actor, `normalizer/<key>/{mean,std}` for
  the actor and history observations, and `metadata` (a JSON string, see export.py).
  """
  try:
    with np.load(path, allow_pickle=False) as npz:
      arrays = {k: npz[k] for k in npz.files}
  except FileNotFoundError:
    raise FileNotFoundError(f"No exported policy at {path}") from None
  except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
    raise ValueError(f"{path} is not a readable .npz policy export ({type(e).__name__}: {e})") from None
  if "metadata" not in arrays:
    raise ValueError(f"{path} has no 'metadata' entry: not an mjx_morl policy export")
  try:
    metadata = json.loads(str(arrays.pop("metadata")))
  except json.JSONDecodeError as e:
    raise ValueError(f"{path}: metadata is not valid JSON ({e})") from None
  if metadata.get("format_version") != FORMAT_VERSION:
    raise ValueError(f"{path}: export format version {metadata.get('format_version')!r}, this module reads "
                     f"version {FORMAT_VERSION}; re-export the policy")
  missing = [k for k in METADATA_KEYS if k not in metadata]
  if missing:
    raise ValueError(f"{path}: metadata lacks {missing}")
  sizes = metadata["layer_sizes"]
  if not (isinstance(sizes, dict) and all(
      isinstance(sizes.get(n), list) and len(sizes[n]) >= 2 and all(isinstance(k, int) and k > 0 for k in sizes[n])
      for n in NETWORKS)):
    raise ValueError(f"{path}: metadata layer_sizes must map {list(NETWORKS)} to [input, ..., output] sizes, got "
                     f"{sizes!r}; re-export the policy")
  if metadata["activation"] not in ACTIVATIONS:
    raise ValueError(f"{path}: unknown activation {metadata['activation']!r}; known: {sorted(ACTIVATIONS)}")
  _check_arrays(path, arrays, metadata)
  return arrays, metadata


def _check_arrays(path, arrays, metadata):
  shapes, unchained = _shapes(metadata)
  missing = sorted(set(shapes) - set(arrays))
  if missing:
    raise ValueError(f"{path} lacks the arrays {missing}")
  if [list(x) for x in ACTOR_FRAME] != metadata["actor_frame"]:
    raise ValueError(f"{path} was exported for the actor frame {metadata['actor_frame']}; this module builds "
                     f"{[list(x) for x in ACTOR_FRAME]}")
  wrong = unchained + [f"{k} {arrays[k].shape} (expected {shape})" for k, shape in shapes.items()
                       if arrays[k].shape != shape]
  if wrong:
    raise ValueError(f"{path}: array shapes do not fit its metadata's layer sizes, history length and joints: "
                     f"{wrong}; re-export the policy")
  bad = sorted(k for k in shapes if not np.all(np.isfinite(arrays[k])))
  if bad:
    raise ValueError(f"{path} holds non-finite values in {bad}")
  # A zero std divides the observation into inf; Brax's normalizer never stores one.
  flat = sorted(k for k in NORMALIZED if not np.all(arrays[f"normalizer/{k}/std"] > 0))
  if flat:
    raise ValueError(f"{path}: normalizer std of {flat} is not positive everywhere; re-export the policy")


def _shapes(metadata) -> tuple[dict, list]:
  """({key of every array an export holds: its shape from the layer sizes}, [layer sizes that do not chain frame ->
  encoder -> actor])."""
  frame = sum(size for _, size in ACTOR_FRAME)
  sizes = metadata["layer_sizes"]
  ends = {"encoder": (metadata["history_length"] * frame, sizes["encoder"][-1]),
          "actor": (frame + sizes["encoder"][-1], len(metadata["joint_names"]))}
  unchained = [f"{name} {sizes[name]} (expected {ends[name][0]} in, {ends[name][1]} out)" for name in NETWORKS
               if (sizes[name][0], sizes[name][-1]) != ends[name]]
  shapes = {f"normalizer/{k}/{s}": (n,) for k, n in (("actor", frame), ("history", ends["encoder"][0]))
            for s in ("mean", "std")}
  for name in NETWORKS:
    for i, (n_in, n_out) in enumerate(zip(sizes[name], sizes[name][1:])):
      shapes[f"{name}/hidden_{i}/kernel"], shapes[f"{name}/hidden_{i}/bias"] = (n_in, n_out), (n_out,)
  return shapes, unchained


def _layers(arrays, name, n_layers):
  return [(arrays[f"{name}/hidden_{i}/kernel"].astype(np.float64), arrays[f"{name}/hidden_{i}/bias"].astype(np.float64))
          for i in range(n_layers)]


def mlp(layers, activation, x):
  """Brax's MLP: dense layers with the activation on all but the last."""
  for i, (kernel, bias) in enumerate(layers):
    x = x @ kernel + bias
    if i < len(layers) - 1:
      x = activation(x)
  return x


class NumpyPolicy:
  """Encoder + actor of an exported policy, with the history, last action and gait clock of a deploy loop.

  `act(joint_pos, joint_vel, gyro, gravity, command, preference)` returns joint position targets for the PD law
  tau = clip(kp (targets - q) - kd qdot, -torque_limit, torque_limit), applied at the physics rate. Every joint
  array is in the order of `joint_names`.
  """

  def __init__(self, arrays: dict, metadata: dict):
    self.metadata = metadata
    sizes = metadata["layer_sizes"]
    self._encoder = _layers(arrays, "encoder", len(sizes["encoder"]) - 1)
    self._actor = _layers(arrays, "actor", len(sizes["actor"]) - 1)
    self._activation = ACTIVATIONS[metadata["activation"]]
    self._normalizer = {k: (arrays[f"normalizer/{k}/mean"].astype(np.float64),
                            arrays[f"normalizer/{k}/std"].astype(np.float64)) for k in NORMALIZED}
    self.joint_names = tuple(metadata["joint_names"])
    self.kp, self.kd, self.torque_limit, self.default_joint_pos = (
        np.asarray(metadata[k], np.float64) for k in ("kp", "kd", "torque_limit", "default_joint_pos"))
    self.control_dt, self.sim_dt = metadata["control_dt"], metadata["sim_dt"]
    self.force_to_velocity, self.torque_to_yaw_rate = metadata["force_to_velocity"], metadata["torque_to_yaw_rate"]
    self.gait_frequency = metadata["gait_frequency"]
    # False: the gait clock runs at zero command too (step in place), as the env with env.stand_when_still=False.
    # Exports from before the field stood still. A deploy loop may change it between steps.
    self.stand_when_still = bool(metadata.get("stand_when_still", True))
    # None for a preference-conditioned (MORL) policy; else the one (w_c, w_f, w_r) it was trained with.
    trained = metadata.get("trained_preference")
    self.trained_preference = None if trained is None else tuple(trained)
    self.history_length = metadata["history_length"]
    self._action_scale, self._action_clip = metadata["action_scale"], metadata["action_clip"]
    self.reset()

  @classmethod
  def load(cls, path) -> "NumpyPolicy":
    return cls(*load_arrays(path))

  def reset(self) -> None:
    """A new episode: empty history, zero last action, gait phase 0."""
    self._history = None  # [T, 51] once the first frame is seen
    self._last_action = np.zeros(len(self.joint_names))
    self._phase = 0.0

  def act(self, joint_pos, joint_vel, gyro, gravity, command, preference) -> np.ndarray:
    """One policy step: joint position targets [12] (rad).

    Args:
      joint_pos, joint_vel: [12] measured q (rad) and qdot (rad/s).
      gyro: [3] base angular velocity, base frame (rad/s).
      gravity: [3] projected gravity, base frame (unit vector; (0, 0, -1) upright).
      command: [3] (v_x, v_y, w_z) in the heading frame (m/s, rad/s). Any non-zero entry walks at the default
        gait frequency; all zeros stands (gait frequency 0) unless `stand_when_still` is False, as the env's
        `set_conditions` does.
      preference: [3] (w_c, w_f, w_r) with w_c >= 0, w_f >= 0, w_c + w_f = 2 (within 1e-3) and w_r >= 0.
        A changed command or preference holds for the whole history, as after the env's `set_conditions`.

    Raises:
      ValueError: an input of the wrong shape, a non-finite value, or a preference off that simplex.
    """
    n = len(self.joint_names)
    inputs = _checked(dict(joint_pos=(joint_pos, n), joint_vel=(joint_vel, n), gyro=(gyro, 3),
                           gravity=(gravity, 3), command=(command, 3), preference=(preference, 3)))
    _check_preference(inputs["preference"])
    walking = np.any(inputs["command"] != 0) or not self.stand_when_still
    frequency = self.gait_frequency if walking else 0.0
    frame = self._frame(inputs, frequency)
    if self._history is None:
      self._history = np.tile(frame, (self.history_length, 1))
    else:
      self._history = np.concatenate([self._history[1:], frame[None]])
      self._history[:, :6] = frame[:6]
    action = np.clip(self._action(frame, self._history.reshape(-1)), -self._action_clip, self._action_clip)
    self._last_action = action
    # The env advances the clock after the action and before the next frame.
    self._phase = np.mod(self._phase + self.control_dt * frequency, 1.0)
    return self.default_joint_pos + self._action_scale * action

  def _frame(self, inputs, frequency) -> np.ndarray:
    angle = 2 * np.pi * self._phase
    values = dict(
        preference=inputs["preference"], command=inputs["command"], gravity=inputs["gravity"],
        angular_velocity=inputs["gyro"], gait_signal=np.array([np.cos(angle), np.sin(angle)]) * (frequency > 0),
        gait_frequency=np.array([frequency]), joint_pos=inputs["joint_pos"] - self.default_joint_pos,
        joint_vel=inputs["joint_vel"], last_action=self._last_action)
    return np.concatenate([values[name] for name, _ in ACTOR_FRAME])

  def _action(self, frame, history) -> np.ndarray:
    normalize = lambda x, key: (x - self._normalizer[key][0]) / self._normalizer[key][1]
    actor_obs = normalize(frame, "actor")
    latent = mlp(self._encoder, self._activation, normalize(history, "history"))
    return mlp(self._actor, self._activation, np.concatenate([actor_obs, latent]))


def heading_hold_gain(gain) -> float:
  """`gain` ((rad/s) per rad of heading error) as a float, or a ValueError unless it is finite and >= 0."""
  if not (np.isfinite(gain) and gain >= 0):
    raise ValueError(f"heading-hold gain must be finite and >= 0 (rad/s per rad of heading error), got {gain}")
  return float(gain)


def held_yaw_rate(yaw_rate, target, heading, gain, limit, xp=np):
  """The yaw-rate command that steers back to `target` heading: yaw_rate + gain * wrap(target - heading), clipped
  to [-limit, limit] (rad/s; headings in rad). xp: numpy, or jax.numpy where `evaluate` runs it compiled."""
  error = xp.arctan2(xp.sin(target - heading), xp.cos(target - heading))
  return xp.clip(yaw_rate + gain * error, -limit, limit)


class HeadingHold:
  """An outer loop for a deploy loop that holds the heading a command implies (legged_gym's heading command).

  The policy tracks a yaw rate in its heading frame and observes no heading, so it drifts in yaw, faster against a
  pull. `HeadingHold` keeps a target heading, turned at the commanded yaw rate every control step, and passes on
  the command with `held_yaw_rate` in place of its yaw rate; the policy sees only that command. It fights a yaw
  torque the policy would comply with, so it is for tracking.
  """

  def __init__(self, gain: float, control_dt: float, max_yaw_rate: float):
    self.gain = heading_hold_gain(gain)
    self.control_dt, self.max_yaw_rate = float(control_dt), float(max_yaw_rate)
    self.target = None  # rad; the first call's heading

  @classmethod
  def for_policy(cls, policy: "NumpyPolicy", gain: float) -> "HeadingHold":
    """At the policy's control rate, the yaw rate bounded by its training range."""
    return cls(gain, policy.control_dt, max(np.abs(policy.metadata["command_range"]["w_z"])))

  def reset(self) -> None:
    self.target = None

  def __call__(self, command, heading: float) -> np.ndarray:
    """The command [3] (v_x, v_y, w_z) to give the policy this control step, the trunk's heading (rad) measured."""
    inputs = _checked(dict(command=(command, 3), heading=(np.atleast_1d(heading), 1)))
    command, heading = inputs["command"].copy(), inputs["heading"][0]
    if self.target is None:
      self.target = heading
    yaw_rate = command[2]
    command[2] = held_yaw_rate(yaw_rate, self.target, heading, self.gain, self.max_yaw_rate)
    self.target += yaw_rate * self.control_dt
    return command


def _checked(inputs: dict) -> dict:
  out = {}
  for name, (value, size) in inputs.items():
    x = np.asarray(value, np.float64)
    if x.shape != (size,):
      raise ValueError(f"{name} must have shape ({size},), got {x.shape}")
    if not np.all(np.isfinite(x)):
      raise ValueError(f"{name} holds non-finite values: {x}")
    out[name] = x
  return out


def _check_preference(w: np.ndarray) -> None:
  w_c, w_f, w_r = w
  if min(w_c, w_f, w_r) < 0 or abs(w_c + w_f - 2.0) > PREFERENCE_TOLERANCE:
    raise ValueError(f"preference (w_c, w_f, w_r) = {tuple(map(float, w))} is off the simplex: need w_c, w_f, "
                     f"w_r >= 0 and w_c + w_f = 2 (within {PREFERENCE_TOLERANCE})")
