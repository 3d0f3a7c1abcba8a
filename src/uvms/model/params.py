"""Every physical coefficient of the paper's UVMS, with its source.

The paper (Table 1) gives only the vehicle's box size and mass and the links'
lengths and masses. Everything hydrodynamic is our documented choice:

* **Vehicle added mass and damping** are scaled from the ROMEO ROV (Caccia,
  Indiveri & Veruggio, "Modeling and identification of open-frame variable
  configuration underwater vehicles", IEEE JOE 25(2), 2000), a frame vehicle
  of similar size (1.3×0.9×1.0 m, ≈450 kg in air). ROMEO's identified
  inertia incl. added mass is (700, 900, 1000) kg in surge/sway/heave, its
  linear damping (50, 150, 115, yaw 24) and quadratic damping
  (320, 360, 430, yaw 31), SI units.

  - Added mass: ROMEO's added-to-rigid mass ratios (250/450, 450/450,
    550/450) applied to our 220 kg, i.e. an open frame of the same build
    density. Yaw: 40 % of our rigid yaw inertia (ROMEO's yaw entry is not
    separable from its rigid part).
  - Damping: scaled by the ratio of projected areas normal to each axis
    (ours 0.99, 1.53, 1.87 m² vs ROMEO's 0.90, 1.17, 1.30 m²: factors 1.10,
    1.31, 1.44). Yaw damping integrates the lever arm along the length: linear
    yaw drag scales with L³ (factor (1.7/1.3)³ = 2.24: 24 → 54 N·m·s),
    quadratic with L⁴ (factor 2.93: 31 → 91 N·m·s²).

* **Arm links** are slender cylinders. Diameters are our choice (Fig. 1 shows
  tubes), picked so that each link is close to neutrally buoyant in fresh
  water, as the paper says the whole UVMS is. Strip theory per unit length
  (Newman, *Marine Hydrodynamics*, 1977; Fossen, *Handbook of Marine
  Craft Hydrodynamics and Motion Control*, 2011): transverse added mass
  ρπr² (C_a = 1), no axial added mass; transverse quadratic drag
  ½ρC_d·2r·|v⊥|v⊥ with C_d = 1.2 (circular cylinder, subcritical Re ≈ 10⁴),
  axial drag neglected.

* **Joint viscous friction** (gear train, shaft seals, and for a voltage
  driven motor its back-EMF) is not given in the paper. A torque-driven
  joint whose only damping is quadratic drag has no linear damping at rest,
  and the published law acts like PI on position (docs/paper-reading.md), which needs
  linear damping d > M_ii·K_P/(1+K_D) to be stable at all (derived and
  checked in :mod:`uvms.stability.linear`). For q2 with Section IV's gains
  that bound is ≈ 1.9 N·m·s/rad. We default to 3 N·m·s/rad on joints 1–4
  (the order of a small gearmotor's output damping through a high-ratio
  planetary gear) and 0.01 on the light wrist-roll joint 5.

* **Water density** 1000 kg/m³ (the paper's pool; use 1025 for sea water).

Frames: the inertial frame is NED (z is depth, positive down); the vehicle
body frame is x forward, y starboard, z down, origin at the centre of
gravity. See :mod:`uvms.model.build` for the arm's geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..errors import PhysicsError, ShapeError

#: Gravitational acceleration, m/s².
GRAVITY = 9.81

DOF_NAMES: tuple[str, ...] = ("x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5")
#: Unit of each generalized coordinate.
DOF_UNITS: tuple[str, ...] = ("m", "m", "m", "rad", "rad", "rad", "rad", "rad", "rad")


def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have {n} entries, got shape {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise PhysicsError(f"{name} must be finite, got {value!r}")
    arr.setflags(write=False)
    return arr


def _positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise PhysicsError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class VehicleParams:
    """The 4-DOF vehicle (Table 1 and the ROMEO-scaled hydrodynamics).

    Attributes
    ----------
    mass : kg, 220 (Table 1).
    size : (3,) m, length (x) × width (y) × height (z): 1.7 × 1.1 × 0.9.
        Table 1 writes L×H×W = 1.7×0.9×1.1 m.
    added_mass : (4,) [X_u̇, Y_v̇, Z_ẇ, N_ṙ] as positive numbers, kg / kg·m².
    linear_damping : (4,) [X_u, Y_v, Z_w, N_r], N·s/m / N·m·s.
    quadratic_damping : (4,) [X_u|u|, Y_v|v|, Z_w|w|, N_r|r|], N·s²/m² / N·m·s².
    net_buoyancy : N, buoyancy minus weight (> 0: positively buoyant, pushes
        up, i.e. towards −z in NED). 0 = neutral, as in Section IV.
    """

    mass: float = 220.0
    size: tuple[float, float, float] = (1.7, 1.1, 0.9)
    added_mass: tuple[float, ...] = (122.2, 220.0, 268.9, 30.1)
    linear_damping: tuple[float, ...] = (55.0, 196.0, 166.0, 54.0)
    quadratic_damping: tuple[float, ...] = (352.0, 471.0, 619.0, 91.0)
    net_buoyancy: float = 0.0

    def __post_init__(self):
        _positive("vehicle.mass", self.mass)
        s = _vec("vehicle.size", self.size, 3)
        for i, v in enumerate(s):
            _positive(f"vehicle.size[{i}]", v)
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            arr = _vec(f"vehicle.{name}", getattr(self, name), 4)
            if np.any(arr < 0):
                raise PhysicsError(f"vehicle.{name} must be >= 0, got {list(arr)}")
        if not np.isfinite(self.net_buoyancy):
            raise PhysicsError(f"vehicle.net_buoyancy must be finite, got {self.net_buoyancy!r}")

    @property
    def rigid_inertia(self) -> np.ndarray:
        """(3,) principal moments of a uniform box about its centre, kg·m²."""
        length, width, height = np.asarray(self.size, dtype=float)
        m = float(self.mass)
        with np.errstate(over="ignore", invalid="ignore"):
            return np.array(
                [
                    m * (width**2 + height**2) / 12.0,
                    m * (length**2 + height**2) / 12.0,
                    m * (length**2 + width**2) / 12.0,
                ]
            )


@dataclass(frozen=True)
class ArmParams:
    """The 5-link arm (Table 1), its joints and its strip-theory hydrodynamics.

    Attributes
    ----------
    lengths : (5,) m, Table 1.
    masses : (5,) kg, Table 1.
    diameters : (5,) m, our choice (near-neutral links).
    mount : (3,) m, joint 1's position in the vehicle body frame: front, on
        the centre line, on the bottom face.
    drag_coefficient : transverse C_d of each link.
    added_mass_coefficient : transverse C_a of each link.
    joint_damping : (5,) N·m·s/rad viscous friction at each joint.
    net_buoyancy : (5,) N, buoyancy minus weight of each link (0 = neutral).
    armature : (5,) kg·m², drive inertia reflected to each joint (N²·J_rotor);
        added to M's joint diagonal. 0 in Section IV (torque-driven joints).
    strips : Gauss points per link for the strip-theory drag integral.
    """

    lengths: tuple[float, ...] = (0.172, 0.33, 0.33, 0.242, 0.121)
    masses: tuple[float, ...] = (0.8, 1.2, 1.2, 1.0, 0.3)
    diameters: tuple[float, ...] = (0.08, 0.07, 0.07, 0.07, 0.055)
    mount: tuple[float, float, float] = (0.7, 0.0, 0.45)
    drag_coefficient: float = 1.2
    added_mass_coefficient: float = 1.0
    joint_damping: tuple[float, ...] = (3.0, 3.0, 3.0, 3.0, 0.01)
    net_buoyancy: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    armature: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    strips: int = 4

    def __post_init__(self):
        for name in ("lengths", "masses", "diameters"):
            arr = _vec(f"arm.{name}", getattr(self, name), 5)
            for i, v in enumerate(arr):
                _positive(f"arm.{name}[{i}]", v)
        _vec("arm.mount", self.mount, 3)
        for name in ("joint_damping", "armature"):
            arr = _vec(f"arm.{name}", getattr(self, name), 5)
            if np.any(arr < 0):
                raise PhysicsError(f"arm.{name} must be >= 0, got {list(arr)}")
        _vec("arm.net_buoyancy", self.net_buoyancy, 5)
        for name in ("drag_coefficient", "added_mass_coefficient"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise PhysicsError(f"arm.{name} must be finite and >= 0, got {v!r}")
        if not (isinstance(self.strips, int) and 1 <= self.strips <= 16):
            raise PhysicsError(f"arm.strips must be an integer in [1, 16], got {self.strips!r}")


@dataclass(frozen=True)
class UVMSParams:
    """All parameters of the plant.

    Attributes
    ----------
    vehicle, arm : see :class:`VehicleParams`, :class:`ArmParams`.
    hydrodynamics : False gives the bare rigid-body system: no added mass,
        no damping (hydrodynamic or joint friction), no restoring forces.
    restoring : include weight/buoyancy (g(ζ) in Eq. 1). Neutral by default,
        so g = 0 as in Section IV unless a net buoyancy is set.
    water_density : kg/m³.
    current : (3,) m/s, constant ocean current in the inertial (NED) frame.
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    arm: ArmParams = field(default_factory=ArmParams)
    hydrodynamics: bool = True
    restoring: bool = True
    water_density: float = 1000.0
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        _positive("water_density", self.water_density)
        _vec("current", self.current, 3)

    def replace(self, **changes) -> UVMSParams:
        """A copy with top-level fields changed (``vehicle=...``, ``current=...``)."""
        names = {f.name for f in fields(self)}
        bad = sorted(set(changes) - names)
        if bad:
            raise PhysicsError(f"unknown UVMS parameter(s) {bad}; valid: {sorted(names)}")
        return replace(self, **changes)
