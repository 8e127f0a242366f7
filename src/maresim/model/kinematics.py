"""Kinematics of eq. (2)-(3): zyx Euler angles, the body-to-earth rotation J and the rate matrix T.

J = Rz(psi) Ry(theta) Rx(phi) (docs/conventions.md: eq. 3 prints the factors in another order); the Euler
rates are [phi_dot, theta_dot, psi_dot] = T(phi, theta) [p, q, r] (Fossen 2021, eq. 2.29), singular at
theta = +-90 deg. Kernels work on plain arrays and write into given outputs (no allocation).
"""

from __future__ import annotations

import numpy as np
from ..compiled import inline_kernel


@inline_kernel
def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """J(phi, theta, psi): body-to-earth rotation, zyx convention."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    rotation = np.empty((3, 3))
    rotation[0, 0] = cpsi * cth
    rotation[0, 1] = -spsi * cphi + cpsi * sth * sphi
    rotation[0, 2] = spsi * sphi + cpsi * cphi * sth
    rotation[1, 0] = spsi * cth
    rotation[1, 1] = cpsi * cphi + sphi * sth * spsi
    rotation[1, 2] = -cpsi * sphi + sth * spsi * cphi
    rotation[2, 0] = -sth
    rotation[2, 1] = cth * sphi
    rotation[2, 2] = cth * cphi
    return rotation


@inline_kernel
def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T(phi, theta) with [phi_dot, theta_dot, psi_dot] = T [p, q, r]."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, tth = np.cos(theta), np.tan(theta)
    rates = np.empty((3, 3))
    rates[0, 0] = 1.0
    rates[0, 1] = sphi * tth
    rates[0, 2] = cphi * tth
    rates[1, 0] = 0.0
    rates[1, 1] = cphi
    rates[1, 2] = -sphi
    rates[2, 0] = 0.0
    rates[2, 1] = sphi / cth
    rates[2, 2] = cphi / cth
    return rates


@inline_kernel
def body_to_earth(cphi, sphi, cth, sth, cpsi, spsi, u, v, w):
    """J (u, v, w): a body-frame vector in the earth frame (north, east, down), from the attitude's
    cosines and sines."""
    north = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
    east = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
    down = -sth * u + cth * sphi * v + cth * cphi * w
    return north, east, down


@inline_kernel
def pose_rate(cphi, sphi, cth, sth, cpsi, spsi, nu_r, current, out):
    """eta_dot = [J v_r(1:3) + v_f ; T v_r(4:6)] from the attitude's cosines and sines.

    The current v_f enters the position only (docs/conventions.md).
    """
    u, v, w, p, q, r = nu_r[0], nu_r[1], nu_r[2], nu_r[3], nu_r[4], nu_r[5]
    north, east, down = body_to_earth(cphi, sphi, cth, sth, cpsi, spsi, u, v, w)
    out[0] = north + current[0]
    out[1] = east + current[1]
    out[2] = down + current[2]
    q_sphi_r_cphi = q * sphi + r * cphi
    inverse_cth = 1.0 / cth
    out[3] = p + q_sphi_r_cphi * sth * inverse_cth
    out[4] = q * cphi - r * sphi
    out[5] = q_sphi_r_cphi * inverse_cth


@inline_kernel
def earth_to_body(cphi, sphi, cth, sth, cpsi, spsi, north, east, down):
    """J^T (north, east, down): an earth-frame vector in the body frame, from the attitude's cosines and sines."""
    u = cpsi * cth * north + spsi * cth * east - sth * down
    v = (-spsi * cphi + cpsi * sth * sphi) * north + (cpsi * cphi + sphi * sth * spsi) * east + cth * sphi * down
    w = (spsi * sphi + cpsi * cphi * sth) * north + (-cpsi * sphi + sth * spsi * cphi) * east + cth * cphi * down
    return u, v, w


@inline_kernel
def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = np.fmod(angle + np.pi, 2.0 * np.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * np.pi
    return wrapped - np.pi


#: The slots of an attitude memo (:func:`cos_sin`): the roll's, the pitch's and the yaw's angle, cosine and sine.
ATTITUDE_MEMO_SIZE = 9
ROLL_SLOT, PITCH_SLOT, YAW_SLOT = 0, 1, 2


@inline_kernel
def clear_attitude_memo(memo):
    """A memo that knows no angle (NaN equals none)."""
    for i in range(ATTITUDE_MEMO_SIZE):
        memo[i] = np.nan


@inline_kernel
def cos_sin(memo, slot, angle):
    """(cos, sin) of ``angle``: those the memo keeps in ``slot`` (angle, cosine, sine) when it was that angle, bit
    for bit (-0.0 is not 0.0: their sines differ), else computed and kept. The same function of the same
    argument: what the loop's blocks read of one attitude within a tick (the estimate, the controllers and the
    plant's first stage read the same angles when the instruments are exact) is computed once."""
    at = 3 * slot
    kept = memo[at]
    if angle == kept and (angle != 0.0 or np.copysign(1.0, angle) == np.copysign(1.0, kept)):
        return memo[at + 1], memo[at + 2]
    c, s = np.cos(angle), np.sin(angle)
    memo[at], memo[at + 1], memo[at + 2] = angle, c, s
    return c, s
