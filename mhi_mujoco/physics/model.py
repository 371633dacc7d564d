"""Finding, loading and reading the MHI's MJCF model.

The engine addresses the model only through the names listed at the top of
``models/mhi.xml``; :class:`MhiLayout` turns them into indices once, and says which
name is missing if a model lacks one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from mhi_mujoco.core.errors import ModelError
from mhi_mujoco.core.resources import find
from mhi_mujoco.physics.device import MOUNT_JOINTS, add_compliant_mount, joint_lever_arms

DEFAULT_MODEL = "mhi.xml"


def load_model(path: Path, compliant_mount_kg: float | None = None) -> mujoco.MjModel:
    """Compile an MJCF file, turning MuJoCo's errors into a one-line ModelError.

    Args:
      path: the MJCF file.
      compliant_mount_kg: None for the model as written; a mass [kg] to give the
        device's base three sprung slides of that mass (:mod:`mhi_mujoco.physics.device`).
    """
    try:
        if compliant_mount_kg is None:
            return mujoco.MjModel.from_xml_path(str(path))
        spec = mujoco.MjSpec.from_file(str(path))
        add_compliant_mount(spec, compliant_mount_kg)
        return spec.compile()
    except (ValueError, OSError) as error:
        message = " ".join(str(error).split())
        raise ModelError(f"model {path}: {message}") from None


def scenario_model(scenario) -> mujoco.MjModel:
    """The compiled model a scenario runs: its MJCF, with the device's compliant mount
    when the scenario asks for one."""
    path = find("model", scenario.model, scenario.source_dir, field="model")
    return load_model(path, scenario.device.model_mount_kg)


def model_key(scenario) -> str:
    """Names the compiled model of :func:`scenario_model` (equal keys, equal models)."""
    path = str(find("model", scenario.model, scenario.source_dir, field="model"))
    mount = scenario.device.model_mount_kg
    return path if mount is None else f"{path}+mount({mount!r} kg)"


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        label = kind.name.removeprefix("mjOBJ_").lower()
        raise ModelError(f"model has no {label} named {name!r}, which the engine needs")
    return index


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, *names: str) -> np.ndarray:
    return np.array([_id(model, kind, name) for name in names])


@dataclasses.dataclass(frozen=True)
class MhiLayout:
    """Indices and constants of an MHI model that the engine uses.

    Attributes:
      platform_qpos: qpos addresses of platform_x, platform_y, platform_yaw, (3,).
      platform_actuators: actuator ids of the platform velocity servos, (3,).
      arm_actuators: actuator ids of the end-effector force, (3,).
      hand_actuators: actuator ids of the operator's arm impedance, (3,).
      ee_in_arm_base: sensordata slice of the arm-relative end-effector position.
      ee_world: sensordata slice of the true end-effector position.
      hand_body: body id of the operator's hand.
      arm_base_in_platform: the device frame's origin in the platform frame, (3,) [m].
      platform_height_m: height of the platform frame's origin [m].
      workspace_centre: end-effector position in the device frame at q = 0, (3,) [m].
      wall_mocap: mocap index of the wall body.
      arm_dofs: dof addresses of arm_yaw, arm_shoulder, arm_elbow, (3,).
      arm_lever: each arm dof's end-effector lever arm at q = 0, (3,) [m/rad].
      mount_joints: joint ids of the compliant mount's slides, (3,), or None for a
        rigid mount.
      platform_inertia: the platform's mass along x and y and its inertia about z at
        the reference pose (the mass matrix's diagonal), (3,) [kg, kg, kg·m²].
    """

    platform_qpos: np.ndarray
    platform_actuators: np.ndarray
    arm_actuators: np.ndarray
    hand_actuators: np.ndarray
    ee_in_arm_base: slice
    ee_world: slice
    hand_body: int
    arm_base_in_platform: np.ndarray
    platform_height_m: float
    workspace_centre: np.ndarray
    wall_mocap: int
    arm_dofs: np.ndarray
    arm_lever: np.ndarray
    mount_joints: np.ndarray | None
    platform_inertia: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> MhiLayout:
        obj = mujoco.mjtObj
        platform_joints = _ids(model, obj.mjOBJ_JOINT, "platform_x", "platform_y", "platform_yaw")
        if not np.array_equal(np.diff(model.jnt_qposadr[platform_joints]), [1, 1]):
            raise ModelError("joints platform_x, platform_y, platform_yaw must be consecutive")
        platform_body = _id(model, obj.mjOBJ_BODY, "platform")
        arm_base = _id(model, obj.mjOBJ_SITE, "arm_base")
        # The device's base sits on a body 'arm_mount' (a child of the platform, which a
        # compliant mount gives slides), or, in a model without one, on the platform.
        mount = mujoco.mj_name2id(model, obj.mjOBJ_BODY, "arm_mount")
        if mount >= 0 and (
            model.body_parentid[mount] != platform_body
            or not np.allclose(model.body_quat[mount], [1, 0, 0, 0])
        ):
            raise ModelError("body 'arm_mount' must be a child of 'platform' with its axes aligned")
        base_body = mount if mount >= 0 else platform_body
        if model.site_bodyid[arm_base] != base_body or not np.allclose(
            model.site_quat[arm_base], [1, 0, 0, 0]
        ):
            raise ModelError(
                f"site 'arm_base' must sit on body '{model.body(base_body).name}' with its axes "
                "aligned"
            )
        base_offset = model.body_pos[mount] if mount >= 0 else np.zeros(3)
        if not np.allclose(model.body_pos[platform_body][:2], 0.0):
            raise ModelError("body 'platform' must start at x = y = 0 (its slides carry the pose)")
        wall_body = _id(model, obj.mjOBJ_BODY, "wall")
        if model.body_mocapid[wall_body] < 0:
            raise ModelError("body 'wall' must be a mocap body")

        def sensor_slice(name: str) -> slice:
            index = _id(model, obj.mjOBJ_SENSOR, name)
            start = model.sensor_adr[index]
            return slice(start, start + model.sensor_dim[index])

        arm_joints = _ids(model, obj.mjOBJ_JOINT, "arm_yaw", "arm_shoulder", "arm_elbow")
        arm_dofs = model.jnt_dofadr[arm_joints]
        mount_joints = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, n) for n in MOUNT_JOINTS]
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        mass_matrix = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass_matrix)
        platform_dofs = model.jnt_dofadr[platform_joints]
        ee_rel = sensor_slice("ee_in_arm_base")
        return cls(
            platform_qpos=model.jnt_qposadr[platform_joints],
            platform_actuators=_ids(
                model, obj.mjOBJ_ACTUATOR, "platform_vx", "platform_vy", "platform_wz"
            ),
            arm_actuators=_ids(model, obj.mjOBJ_ACTUATOR, "arm_fx", "arm_fy", "arm_fz"),
            hand_actuators=_ids(model, obj.mjOBJ_ACTUATOR, "hand_x", "hand_y", "hand_z"),
            ee_in_arm_base=ee_rel,
            ee_world=sensor_slice("ee_world"),
            hand_body=_id(model, obj.mjOBJ_BODY, "hand"),
            arm_base_in_platform=base_offset + model.site_pos[arm_base],
            platform_height_m=float(model.body_pos[platform_body][2]),
            workspace_centre=data.sensordata[ee_rel].copy(),
            wall_mocap=int(model.body_mocapid[wall_body]),
            arm_dofs=arm_dofs,
            arm_lever=joint_lever_arms(model, _id(model, obj.mjOBJ_SITE, "ee"), arm_dofs),
            mount_joints=np.array(mount_joints) if min(mount_joints) >= 0 else None,
            platform_inertia=mass_matrix[platform_dofs, platform_dofs].copy(),
        )
