"""The vehicle packed into one float64 vector for the compiled kernels, and the layout of that vector.

Compiled code reads parameters from a single flat array: passing a tuple of arrays costs a reference
count per member on every call, which dominated the plant step. Offsets below are compile-time
constants; matrices are stored row-major.
"""

from __future__ import annotations

import numpy as np

from .vehicle import Vehicle, added_mass_matrix, mass_matrix, thrust_allocation_matrix

MASS = 0  # m (kg)
WEIGHT = 1  # W = m g (N)
BUOYANCY = 2  # B (N)
CENTER_OF_GRAVITY = 3  # r_g (3)
CENTER_OF_BUOYANCY = 6  # r_b (3)
INERTIA = 9  # I about the origin (3 x 3)
ADDED_MASS = 18  # M_A (6 x 6)
MASS_INVERSE = 54  # (M_RB + M_A)^-1 (6 x 6)
LINEAR_DAMPING = 90  # X_u ... N_r (6)
QUADRATIC_DAMPING = 96  # X_u|u| ... N_r|r| (6)
LIFT = 102  # Y_uv, Z_uw (2)
ALLOCATION = 104  # P (6 x 4)
MAX_FORCE = 128  # per thruster (4)
TIME_CONSTANT = 132  # per thruster (4)
DIAMETER = 136  # hull diameter (m), for the surface
SIZE = 137


def pack_vehicle(vehicle: Vehicle) -> np.ndarray:
    """The packed parameter vector of a validated vehicle (thrusters in the order port, starboard, fore, aft)."""
    body = vehicle.rigid_body
    linear = vehicle.damping.linear
    quadratic = vehicle.damping.quadratic
    lift = vehicle.damping.lift
    thrusters = vehicle.thrusters_in_order()
    params = np.zeros(SIZE)
    params[MASS] = body.mass
    params[WEIGHT] = body.weight
    params[BUOYANCY] = body.buoyancy
    params[CENTER_OF_GRAVITY:CENTER_OF_GRAVITY + 3] = body.center_of_gravity
    params[CENTER_OF_BUOYANCY:CENTER_OF_BUOYANCY + 3] = body.center_of_buoyancy
    params[INERTIA:INERTIA + 9] = np.asarray(body.inertia).ravel()
    params[ADDED_MASS:ADDED_MASS + 36] = added_mass_matrix(vehicle.added_mass).ravel()
    params[MASS_INVERSE:MASS_INVERSE + 36] = np.linalg.inv(mass_matrix(vehicle)).ravel()
    params[LINEAR_DAMPING:LINEAR_DAMPING + 6] = [linear.X_u, linear.Y_v, linear.Z_w, linear.K_p, linear.M_q, linear.N_r]
    params[QUADRATIC_DAMPING:QUADRATIC_DAMPING + 6] = [
        quadratic.X_uu, quadratic.Y_vv, quadratic.Z_ww, quadratic.K_pp, quadratic.M_qq, quadratic.N_rr,
    ]
    params[LIFT:LIFT + 2] = [lift.Y_uv, lift.Z_uw]
    params[ALLOCATION:ALLOCATION + 24] = thrust_allocation_matrix(thrusters).ravel()
    params[MAX_FORCE:MAX_FORCE + 4] = [t.max_force for t in thrusters]
    params[TIME_CONSTANT:TIME_CONSTANT + 4] = [t.time_constant for t in thrusters]
    params[DIAMETER] = vehicle.vehicle.diameter
    return params


def max_force(params: np.ndarray) -> np.ndarray:
    return params[MAX_FORCE:MAX_FORCE + 4]
