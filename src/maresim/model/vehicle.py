"""The vehicle's parameters (one frozen record per concept) and the matrices of eq. (4) built from them.

Conventions: body origin at the centre of buoyancy, forward-starboard-down axes, SNAME symbols and
signs (hydrodynamic derivatives are negative). The records are validated once, when a vehicle file is
read (:mod:`maresim.model.vehicle_file`); the kernels only see the arrays of :mod:`maresim.model.plant`.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field
from pydantic.dataclasses import dataclass

from ..validation import RECORD_CONFIG, Matrix3, Real, Text, Vector3

#: Gravitational acceleration (m/s^2).
GRAVITY = 9.81

#: The four thrusters every vehicle has, in the order of the thrust vector f_p.
THRUSTER_NAMES = ("port", "starboard", "fore", "aft")
#: The pairs of section III and the axes each pair controls (indices into nu = [u v w p q r]): the
#: stern pair surge and yaw, the vertical pair heave and pitch.
HORIZONTAL_PAIR, HORIZONTAL_AXES = ("port", "starboard"), (0, 5)
VERTICAL_PAIR, VERTICAL_AXES = ("fore", "aft"), (2, 4)

Positive = Annotated[Real, Field(gt=0)]
NonNegative = Annotated[Real, Field(ge=0)]
#: A damping derivative: dissipative under the SNAME sign convention, so never positive.
Dissipative = Annotated[Real, Field(le=0)]

_record = dataclass(frozen=True, slots=True, kw_only=True, config=RECORD_CONFIG)


@_record
class Description:
    """What the vehicle is and where its numbers come from."""

    name: Text
    notes: str
    length: Positive
    diameter: Positive


@_record
class RigidBody:
    """Mass properties. ``inertia`` is about the body origin (the CB); ``net_buoyancy`` is B - W (N)."""

    mass: Positive
    net_buoyancy: Real
    center_of_gravity: Vector3
    center_of_buoyancy: Vector3
    inertia: Matrix3

    @property
    def weight(self) -> float:
        return self.mass * GRAVITY

    @property
    def buoyancy(self) -> float:
        return self.weight + self.net_buoyancy


@_record
class AddedMass:
    """Added-mass derivatives (kg, kg m, kg m^2); M_A is minus the matrix they form (Fossen 2021, sec. 6.3)."""

    X_udot: Real
    Y_vdot: Real
    Z_wdot: Real
    K_pdot: Real
    M_qdot: Real
    N_rdot: Real
    Y_rdot: Real
    N_vdot: Real
    Z_qdot: Real
    M_wdot: Real


@_record
class LinearDamping:
    """Linear damping derivatives X_u ... N_r (SI)."""

    X_u: Dissipative
    Y_v: Dissipative
    Z_w: Dissipative
    K_p: Dissipative
    M_q: Dissipative
    N_r: Dissipative


@_record
class QuadraticDamping:
    """Quadratic damping derivatives X_u|u| ... N_r|r|, written X_uu ... N_rr."""

    X_uu: Dissipative
    Y_vv: Dissipative
    Z_ww: Dissipative
    K_pp: Dissipative
    M_qq: Dissipative
    N_rr: Dissipative


@_record
class BodyLift:
    """Body lift as Y = Y_uv |u| v and Z = Z_uw |u| w, acting at the origin (dissipative for any sign of u)."""

    Y_uv: Dissipative
    Z_uw: Dissipative


@_record
class Damping:
    linear: LinearDamping
    quadratic: QuadraticDamping
    lift: BodyLift


@_record
class Thruster:
    """One thruster: where it is, which way it pushes, how hard, and how fast it responds."""

    name: Literal["port", "starboard", "fore", "aft"]
    position: Vector3
    direction: Vector3
    max_force: Positive
    time_constant: NonNegative


@_record
class Limits:
    """Operating limits: rated depth (m) and top speed through the water (m/s)."""

    rated_depth: Positive
    top_speed: Positive


@_record
class Vehicle:
    """A whole vehicle file: the parameters of eq. (4) and the thrusters behind P."""

    vehicle: Description
    rigid_body: RigidBody
    added_mass: AddedMass
    damping: Damping
    thrusters: tuple[Thruster, ...]
    limits: Limits

    @property
    def name(self) -> str:
        return self.vehicle.name

    def thrusters_in_order(self) -> tuple[Thruster, ...]:
        """The thrusters in the order of f_p: port, starboard, fore, aft."""
        by_name = {t.name: t for t in self.thrusters}
        return tuple(by_name[name] for name in THRUSTER_NAMES)


def skew(vector: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    a1, a2, a3 = vector
    return np.array([[0.0, -a3, a2], [a3, 0.0, -a1], [-a2, a1, 0.0]])


def rigid_body_mass_matrix(body: RigidBody) -> np.ndarray:
    """M_RB about the body origin (Fossen 2021, eq. 3.44), with the CG at r_g."""
    r_g = np.asarray(body.center_of_gravity)
    mass_matrix = np.zeros((6, 6))
    mass_matrix[:3, :3] = body.mass * np.eye(3)
    mass_matrix[:3, 3:] = -body.mass * skew(r_g)
    mass_matrix[3:, :3] = body.mass * skew(r_g)
    mass_matrix[3:, 3:] = np.asarray(body.inertia)
    return mass_matrix


def added_mass_matrix(added: AddedMass) -> np.ndarray:
    """M_A, minus the matrix of added-mass derivatives (zero where the file has no cross term)."""
    a = added
    derivatives = np.zeros((6, 6))
    np.fill_diagonal(derivatives, [a.X_udot, a.Y_vdot, a.Z_wdot, a.K_pdot, a.M_qdot, a.N_rdot])
    derivatives[1, 5] = a.Y_rdot
    derivatives[5, 1] = a.N_vdot
    derivatives[2, 4] = a.Z_qdot
    derivatives[4, 2] = a.M_wdot
    return -derivatives


def mass_matrix(vehicle: Vehicle) -> np.ndarray:
    """M = M_RB + M_A of eq. (4)."""
    return rigid_body_mass_matrix(vehicle.rigid_body) + added_mass_matrix(vehicle.added_mass)


def thrust_allocation_matrix(thrusters: tuple[Thruster, ...]) -> np.ndarray:
    """P (6 x n): column i is [d_i ; r_i x d_i] for thruster i at r_i pushing along the unit vector d_i."""
    columns = []
    for thruster in thrusters:
        direction = np.asarray(thruster.direction)
        position = np.asarray(thruster.position)
        columns.append(np.concatenate([direction, np.cross(position, direction)]))
    return np.column_stack(columns)
