"""The T1 model files and their names: one place that knows where `robots/booster_t1/` is."""
import pathlib

import mujoco
import numpy as np

ROBOT_DIR = pathlib.Path(__file__).resolve().parent.parent / "robots" / "booster_t1"
SCENES = {"flat": "scene_flat.xml", "rough": "scene_rough.xml"}
TERRAINS = ("flat", "rough", "curriculum")
TRUNK = "Trunk"
FLOOR = "floor"  # the scene's ground geom (plane or heightfield)
FLAT_FLOOR = "flat_floor"  # the plane added beside the heightfield for the terrain curriculum
FEET = ("left_foot_link", "right_foot_link")
FOOT_SPHERES = tuple(tuple(f"{side}_foot_{i}" for i in range(1, 5)) for side in ("left", "right"))
FOOT_CONTACT_DISTANCE = 0.005  # m: a foot sphere this close to a contact (or in it) is on the ground
HIDDEN_DEPTH = 1.0  # m below the surface where the inactive ground of the curriculum scene waits


def load_model(terrain: str) -> mujoco.MjModel:
  """The scene for `terrain`; `curriculum` is the rough scene plus a plane, one of them lowered out of reach."""
  if terrain not in TERRAINS:
    raise ValueError(f"Unknown env.terrain {terrain!r}; choose one of {TERRAINS}")
  scene = ROBOT_DIR / SCENES["rough" if terrain == "curriculum" else terrain]
  if terrain != "curriculum":
    return mujoco.MjModel.from_xml_path(str(scene))
  spec = mujoco.MjSpec.from_file(str(scene))
  floor = spec.geom(FLOOR)
  plane = spec.worldbody.add_geom(name=FLAT_FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                  pos=[0, 0, -HIDDEN_DEPTH])
  plane.priority, plane.contype, plane.conaffinity, plane.condim = (
      floor.priority, floor.contype, floor.conaffinity, floor.condim)
  plane.friction = floor.friction
  return spec.compile()


def joint_qpos_indices(model: mujoco.MjModel, joint_names) -> np.ndarray:
  """qpos addresses of the named hinge joints, checked against the model and its actuators."""
  names = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
  actuated = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
  if list(joint_names) != names or names != actuated:
    raise ValueError(
        f"env.joint_names must list the model's actuated joints in model order: {names}; got {list(joint_names)}")
  return np.array([model.jnt_qposadr[model.joint(n).id] for n in joint_names])
