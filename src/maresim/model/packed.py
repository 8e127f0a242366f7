"""The vehicle packed into one float64 vector for the compiled kernels, and the layout of that vector.

Compiled code reads parameters from a single flat array: passing a tuple of arrays costs a reference
count per member on every call, which dominated the plant step. The layout is declared once
(:class:`VehicleParams`); the kernels read ``vehicle[VehicleParams.MASS]``, offsets they compile in.
"""

from __future__ import annotations

import numpy as np

from ..layout import Fields, Layout
from .vehicle import Vehicle, added_mass_matrix, mass_matrix, thrust_allocation_matrix


class VehicleParams(Fields):
    """The vehicle vector: scalars in SI units, vectors in body axes, matrices row-major, thrusters in the
    order port, starboard, fore, aft."""

    MASS = 1  # m (kg)
    WEIGHT = 1  # W = m g (N)
    BUOYANCY = 1  # B (N)
    CENTER_OF_GRAVITY = 3  # r_g (m)
    CENTER_OF_BUOYANCY = 3  # r_b (m)
    INERTIA = 9  # I about the origin (3 x 3)
    ADDED_MASS = 36  # M_A (6 x 6)
    MASS_INVERSE = 36  # (M_RB + M_A)^-1 (6 x 6)
    LINEAR_DAMPING = 6  # X_u ... N_r
    QUADRATIC_DAMPING = 6  # X_u|u| ... N_r|r|
    LIFT = 2  # Y_uv, Z_uw
    ALLOCATION = 24  # P (6 x 4)
    MAX_FORCE = 4  # per thruster (N)
    TIME_CONSTANT = 4  # per thruster (s)
    DIAMETER = 1  # hull diameter (m), for the surface


VEHICLE = Layout.of("vehicle", VehicleParams)
SIZE = VEHICLE.size


def pack_vehicle(vehicle: Vehicle) -> np.ndarray:
    """The packed parameter vector of a validated vehicle (thrusters in the order port, starboard, fore, aft)."""
    body = vehicle.rigid_body
    linear = vehicle.damping.linear
    quadratic = vehicle.damping.quadratic
    lift = vehicle.damping.lift
    thrusters = vehicle.thrusters_in_order()
    return VEHICLE.pack(
        MASS=body.mass, WEIGHT=body.weight, BUOYANCY=body.buoyancy,
        CENTER_OF_GRAVITY=body.center_of_gravity, CENTER_OF_BUOYANCY=body.center_of_buoyancy, INERTIA=body.inertia,
        ADDED_MASS=added_mass_matrix(vehicle.added_mass), MASS_INVERSE=np.linalg.inv(mass_matrix(vehicle)),
        LINEAR_DAMPING=[linear.X_u, linear.Y_v, linear.Z_w, linear.K_p, linear.M_q, linear.N_r],
        QUADRATIC_DAMPING=[quadratic.X_uu, quadratic.Y_vv, quadratic.Z_ww, quadratic.K_pp, quadratic.M_qq,
                           quadratic.N_rr],
        LIFT=[lift.Y_uv, lift.Z_uw], ALLOCATION=thrust_allocation_matrix(thrusters),
        MAX_FORCE=[t.max_force for t in thrusters], TIME_CONSTANT=[t.time_constant for t in thrusters],
        DIAMETER=vehicle.vehicle.diameter,
    )


def max_force(params: np.ndarray) -> np.ndarray:
    """The thrusters' saturation forces (N) of a packed vehicle."""
    return params[VEHICLE.slice("MAX_FORCE")]
