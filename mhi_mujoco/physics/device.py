"""The haptic device's imperfections: joint friction and damping, a compliant mount.

The bundled model's device is ideal but for a little joint damping: no Coulomb
friction, a base rigidly fixed to the platform. Real impedance devices have both, and
both matter to stability: physical damping b and Coulomb friction f_c are what the
passivity conditions of a sampled wall trade stiffness against (Colgate & Schenkel,
J. Robotic Systems 14(1), 1997: b > K T/2 + |B|; Abbott & Okamura, IEEE Trans.
Robotics 21(5), 2005: K < 2 f_c / Δ). Everything here is off by default (zero), so
that the existing results keep their values.

Values given at the end-effector, as device data sheets and identification papers
give them, are turned into joint values through the arm's Jacobian at the workspace
centre: a joint whose column of the end-effector Jacobian has length ℓ_j [m/rad] gets
the friction torque f_c ℓ_j and the damping b ℓ_j², which feel like f_c and b at the
end-effector along that joint's own direction of motion.

Plausible values (the ``imperfections`` used by ``scenarios/sweeps/zwidth.toml``):

- Coulomb friction: 0.04 N, the back-drive friction SensAble stated for the PHANToM
  Premium (an impedance device of the same class; no figure is published for the
  Omega, whose parallel direct-drive design is at least as free).
- Viscous damping: the motors' and the links' own damping is well under 1 N·s/m on
  devices of this class (its exact value is rarely published); 0.5 N·s/m is used as
  a generous figure, to show what damping the device itself can contribute.
- Mount: a pedestal of about 2 kg on a structure whose first resonance lies well above
  the hand's band (< 10 Hz) and the platform servos', taken at 50 Hz with 5 % damping
  ratio: k = m (2π·50)² ≈ 2·10⁵ N/m, c = 2 ζ √(k m) ≈ 63 N·s/m. An assumption, argued,
  not a measurement: it is stiff against the hand (~300 N/m) and the walls
  (≤ 1.5 N/mm), soft against the device's own rated stiffness (14.5 N/mm closed loop).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import mujoco
import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import Range, check_fields, require_range

# The mount's three slides, along the device frame's axes (the names the model gets).
MOUNT_JOINTS = ("mount_x", "mount_y", "mount_z")
# Largest ω·dt of the mount's spring on the physics timestep: MuJoCo integrates joint
# stiffness explicitly, so ω = √(k/m) must stay well under 2/dt.
MAX_MOUNT_OMEGA_DT = 0.5


@dataclasses.dataclass(frozen=True, kw_only=True)
class DeviceCfg:
    """The device's imperfections (all zero: the ideal device of the bundled model).

    Attributes:
      friction_n: Coulomb friction at the end-effector [N] (MuJoCo ``frictionloss``).
      damping_n_s_per_m: viscous damping at the end-effector [N·s/m], added to the
        model's own joint damping (MuJoCo ``damping``).
      mount_stiffness_n_per_m: stiffness of the mount between the platform and the
        device's base, along each axis [N/m]; 0 keeps the base rigid.
      mount_damping_n_s_per_m: the mount's damping along each axis [N·s/m].
      mount_mass_kg: mass of the device's base on the mount [kg].
    """

    # The device's peak force is about 12 N: friction beyond a few newtons is no haptic
    # device; damping beyond 100 N·s/m would be felt as thick syrup.
    friction_n: Annotated[float, Range(0.0, 5.0)] = 0.0
    damping_n_s_per_m: Annotated[float, Range(0.0, 100.0)] = 0.0
    mount_stiffness_n_per_m: float = 0.0
    mount_damping_n_s_per_m: Annotated[float, Range(0.0, 1e5)] = 0.0
    mount_mass_kg: Annotated[float, Range(0.1, 50.0)] = 2.0

    def __post_init__(self) -> None:
        check_fields(self, "device.")
        stiffness = self.mount_stiffness_n_per_m
        require_range("device.mount_stiffness_n_per_m", stiffness, 0.0, 1e8)  # finite, ≥ 0
        if 0.0 < stiffness < 1e3:
            raise ScenarioError(
                f"device.mount_stiffness_n_per_m = {stiffness!r}: must be 0 (a rigid mount) "
                "or in [1000, 1e+08]"
            )

    @property
    def compliant_mount(self) -> bool:
        """Whether the device's base sits on sprung slides (a model of its own)."""
        return self.mount_stiffness_n_per_m > 0.0

    @property
    def model_mount_kg(self) -> float | None:
        """What the device changes in the compiled model: the compliant mount's mass,
        None for a rigid mount (stiffness and damping are set per trial)."""
        return self.mount_mass_kg if self.compliant_mount else None

    def check_timestep(self, timestep_s: float) -> None:
        """Refuse a mount too stiff for the physics timestep (one line, the fix named)."""
        if not self.compliant_mount:
            return
        omega = np.sqrt(self.mount_stiffness_n_per_m / self.mount_mass_kg)
        if omega * timestep_s > MAX_MOUNT_OMEGA_DT:
            most = self.mount_mass_kg * (MAX_MOUNT_OMEGA_DT / timestep_s) ** 2
            raise ScenarioError(
                f"device.mount_stiffness_n_per_m = {self.mount_stiffness_n_per_m:g}: too stiff "
                f"for timing.physics_timestep_s = {timestep_s:g} with device.mount_mass_kg = "
                f"{self.mount_mass_kg:g} (at most {most:.3g} N/m; shorten the timestep)"
            )


def add_compliant_mount(spec: mujoco.MjSpec, mass_kg: float) -> None:
    """Give the model's ``arm_mount`` body three slides along its axes and a mass, in
    place. Their stiffness and damping are set per trial on the batch."""
    mount = spec.body("arm_mount")
    if mount is None:
        raise ScenarioError("device.mount_stiffness_n_per_m: the model has no body 'arm_mount'")
    for name, axis in zip(MOUNT_JOINTS, np.eye(3), strict=True):
        mount.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    # A solid cylinder of the pedestal's size (0.04 m radius, 0.13 m tall).
    radius, height = 0.04, 0.13
    lateral = mass_kg * (3 * radius**2 + height**2) / 12
    mount.mass, mount.explicitinertial = mass_kg, True
    mount.inertia = [lateral, lateral, mass_kg * radius**2 / 2]
    mount.ipos = [0.0, 0.0, -height / 2]
    mount.gravcomp = 1.0  # its static sag is not what the mount is for


def joint_lever_arms(model: mujoco.MjModel, site: int, dofs: np.ndarray) -> np.ndarray:
    """ℓ_j: length of each dof's column of the site's translational Jacobian at the
    model's reference pose, (len(dofs),) [m/rad]."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    return np.linalg.norm(jacp[:, dofs], axis=0)
