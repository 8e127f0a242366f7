"""The force terms of eq. (4): Coriolis-centripetal, damping and restoring, as kernels on plain arrays.

(M_RB + M_A) v_r_dot = -(C_RB(v_r) + C_A(v_r) + D_V(v_r)) v_r - g(eta) + P f_p

- C_RB in the parametrisation that does not depend on linear velocity (Fossen 2021, eq. 3.63), so that
  eq. (4) holds in the relative velocity for a constant irrotational current (docs/conventions.md);
- C_A from M_A (Fossen 2021, eq. 6.43): the Munk moment comes from here and is not added again;
- D_V: linear and quadratic diagonal damping plus body lift -Y_uv |u| v, -Z_uw |u| w;
- g(eta) from W, B, r_g, r_b (Fossen 2021, eq. 4.6), with B reduced near the surface: the submerged
  fraction of the hull falls linearly from 1 when the CB is half a diameter deep to 0 when it is half
  a diameter above the water (a simple hydrostatic surface; the paper's missions stay submerged).

The kernels read the packed parameter vector of :mod:`maresim.model.packed` and return the vectors
C v_r, D v_r and g directly; the ``*_matrix`` functions build the matrices themselves, for tests and
for the controllers' reduced models.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from .packed import VehicleParams
from .vehicle import skew


@inline_kernel
def coriolis_vector(nu, params, out):
    """out = (C_RB(nu) + C_A(nu)) nu, at nu = ``nu[0:6]``."""
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    mass = params[VehicleParams.MASS]
    xg, yg, zg = (params[VehicleParams.CENTER_OF_GRAVITY], params[VehicleParams.CENTER_OF_GRAVITY + 1],
                  params[VehicleParams.CENTER_OF_GRAVITY + 2])
    # omega x v, and omega x (r_g x omega)
    wv0 = q * w - r * v
    wv1 = r * u - p * w
    wv2 = p * v - q * u
    rw0 = yg * r - zg * q
    rw1 = zg * p - xg * r
    rw2 = xg * q - yg * p
    wrw0 = q * rw2 - r * rw1
    wrw1 = r * rw0 - p * rw2
    wrw2 = p * rw1 - q * rw0
    # I omega
    i0 = (params[VehicleParams.INERTIA + 0] * p + params[VehicleParams.INERTIA + 1] * q
          + params[VehicleParams.INERTIA + 2] * r)
    i1 = (params[VehicleParams.INERTIA + 3] * p + params[VehicleParams.INERTIA + 4] * q
          + params[VehicleParams.INERTIA + 5] * r)
    i2 = (params[VehicleParams.INERTIA + 6] * p + params[VehicleParams.INERTIA + 7] * q
          + params[VehicleParams.INERTIA + 8] * r)
    # a = M_A nu, for the M_A of a vehicle file: diagonal plus the (v, r) and (w, q) couplings
    a0 = params[VehicleParams.ADDED_MASS + 0] * u
    a1 = params[VehicleParams.ADDED_MASS + 7] * v + params[VehicleParams.ADDED_MASS + 11] * r
    a2 = params[VehicleParams.ADDED_MASS + 14] * w + params[VehicleParams.ADDED_MASS + 16] * q
    a3 = params[VehicleParams.ADDED_MASS + 21] * p
    a4 = params[VehicleParams.ADDED_MASS + 26] * w + params[VehicleParams.ADDED_MASS + 28] * q
    a5 = params[VehicleParams.ADDED_MASS + 31] * v + params[VehicleParams.ADDED_MASS + 35] * r
    # rigid body: [m w x v - m w x (r_g x w) ; m r_g x (w x v) + w x (I w)]
    # added mass: [-a_lin x w ; -a_lin x v - a_ang x w], a_lin = (a0, a1, a2), a_ang = (a3, a4, a5)
    out[0] = mass * (wv0 - wrw0) - (a1 * r - a2 * q)
    out[1] = mass * (wv1 - wrw1) - (a2 * p - a0 * r)
    out[2] = mass * (wv2 - wrw2) - (a0 * q - a1 * p)
    out[3] = mass * (yg * wv2 - zg * wv1) + (q * i2 - r * i1) - (a1 * w - a2 * v) - (a4 * r - a5 * q)
    out[4] = mass * (zg * wv0 - xg * wv2) + (r * i0 - p * i2) - (a2 * u - a0 * w) - (a5 * p - a3 * r)
    out[5] = mass * (xg * wv1 - yg * wv0) + (p * i1 - q * i0) - (a0 * v - a1 * u) - (a3 * q - a4 * p)


@inline_kernel
def damping_vector(nu, params, out):
    """out = D_V(nu) nu; every term is minus a non-positive derivative times a square, so nu^T out >= 0."""
    for i in range(6):
        out[i] = -(params[VehicleParams.LINEAR_DAMPING + i]
                   + params[VehicleParams.QUADRATIC_DAMPING + i] * abs(nu[i])) * nu[i]
    speed = abs(nu[0])
    out[1] -= params[VehicleParams.LIFT] * speed * nu[1]
    out[2] -= params[VehicleParams.LIFT + 1] * speed * nu[2]


@inline_kernel
def submerged_fraction(depth, diameter):
    """Fraction of the buoyancy acting with the CB at ``depth`` (1 below half a diameter, 0 above -half)."""
    return min(max(depth / diameter + 0.5, 0.0), 1.0)


@inline_kernel
def restoring_vector(depth, cphi, sphi, cth, sth, params, out):
    """out = g(eta) (Fossen 2021, eq. 4.6) from depth and the cosines and sines of roll and pitch; z is down."""
    weight = params[VehicleParams.WEIGHT]
    buoyancy = params[VehicleParams.BUOYANCY] * submerged_fraction(depth, params[VehicleParams.DIAMETER])
    net = weight - buoyancy
    mx = params[VehicleParams.CENTER_OF_GRAVITY] * weight - params[VehicleParams.CENTER_OF_BUOYANCY] * buoyancy
    my = params[VehicleParams.CENTER_OF_GRAVITY + 1] * weight - params[VehicleParams.CENTER_OF_BUOYANCY + 1] * buoyancy
    mz = params[VehicleParams.CENTER_OF_GRAVITY + 2] * weight - params[VehicleParams.CENTER_OF_BUOYANCY + 2] * buoyancy
    out[0] = net * sth
    out[1] = -net * cth * sphi
    out[2] = -net * cth * cphi
    out[3] = -my * cth * cphi + mz * cth * sphi
    out[4] = mz * sth + mx * cth * cphi
    out[5] = -mx * cth * sphi - my * sth


def rigid_body_coriolis_matrix(nu: np.ndarray, mass: float, r_g: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """C_RB(nu), independent of the linear velocity (Fossen 2021, eq. 3.63); skew-symmetric."""
    omega = np.asarray(nu[3:])
    s_omega, s_rg = skew(omega), skew(np.asarray(r_g))
    matrix = np.zeros((6, 6))
    matrix[:3, :3] = mass * s_omega
    matrix[:3, 3:] = -mass * s_omega @ s_rg
    matrix[3:, :3] = mass * s_rg @ s_omega
    matrix[3:, 3:] = -skew(np.asarray(inertia) @ omega)
    return matrix


def added_mass_coriolis_matrix(nu: np.ndarray, added_mass: np.ndarray) -> np.ndarray:
    """C_A(nu) (Fossen 2021, eq. 6.43); skew-symmetric, carries the Munk moment."""
    a = np.asarray(added_mass) @ np.asarray(nu)
    matrix = np.zeros((6, 6))
    matrix[:3, 3:] = -skew(a[:3])
    matrix[3:, :3] = -skew(a[:3])
    matrix[3:, 3:] = -skew(a[3:])
    return matrix
