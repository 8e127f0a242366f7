"""Vertical position control of section III.C: controller 2 (PI outer loops, eq. 34-38) and
controller 1 (backstepping, eq. 15-33).

Controller 2 turns depth and pitch errors into the references (w_ref, q_ref) of the vertical velocity
controller. Anti-windup (eq. 38, docs/conventions.md): the integral is held at zero while |e| > e_max and
restarts from zero once the error is back inside; the proportional term uses the error clipped to
e_max. Controller 1 gives the fore and aft thrust directly.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from ..model.kinematics import wrap_angle
from ..model.state import State
from .gains import Gain
from .leg_blocks import Memory
from .velocity import clip, reduced_model_thrust


@inline_kernel
def pi_with_anti_windup(error, integral, kp, ki, max_error, dt):
    """One tick of -K_p e - K_i int(e) dt with eq. (38); returns (output, new integral)."""
    if abs(error) > max_error:
        integral = 0.0
    else:
        integral += error * dt
    return -kp * clip(error, max_error) - ki * integral, integral


@inline_kernel
def depth_reference(z, z_ref, theta, theta_ref, integral, dt, ctrl):
    """w_ref of eq. (36) from e_z = (z - z_ref) / cos(theta) (eq. 34); returns (w_ref, new integral).

    While the pitch error exceeds the gains' priority error, w_ref is 0 and the integral is held: the
    pitch comes first (an addition to the paper; a heave demand at high pitch feeds the Munk moment).
    """
    if abs(wrap_angle(theta - theta_ref)) > ctrl[Gain.PT_PRIORITY_ERROR]:
        return 0.0, integral
    error = (z - z_ref) / np.cos(theta)
    output, integral = pi_with_anti_windup(error, integral, ctrl[Gain.DZ_KP], ctrl[Gain.DZ_KI],
                                           ctrl[Gain.DZ_MAX_ERROR], dt)
    return clip(output, ctrl[Gain.DZ_MAX_W]), integral


@inline_kernel
def pitch_reference(theta, theta_ref, integral, dt, ctrl):
    """q_ref of eq. (37) from e_theta = theta - theta_ref (eq. 35, wrapped); returns (q_ref, new integral)."""
    error = wrap_angle(theta - theta_ref)
    output, integral = pi_with_anti_windup(error, integral, ctrl[Gain.PT_KP], ctrl[Gain.PT_KI],
                                           ctrl[Gain.PT_MAX_ERROR], dt)
    return clip(output, ctrl[Gain.PT_MAX_Q]), integral


#: How a vertical mode's references reach the thrusters (the 5th of its results): tracked by the vertical
#: velocity controller of eq. (12), heave and pitch or the pitch alone; or the mode set the thrust itself.
TRACK_HEAVE_AND_PITCH, TRACK_PITCH, THRUST_SET = 0.0, 1.0, 2.0


@inline_kernel
def pitch_only_thrust(theta_ref, nav, memory, dt, ctrl):
    """The pitch PI (eq. 35, 37) to ``theta_ref`` with the heave left free (its error out of eq. 12), as a
    vertical mode's result (maresim.control.vertical_modes)."""
    q_ref, memory[Memory.INT_THETA] = pitch_reference(nav[State.THETA], theta_ref, memory[Memory.INT_THETA], dt, ctrl)
    return np.nan, theta_ref, np.nan, q_ref, TRACK_PITCH, np.nan


@inline_kernel
def backstepping_thrust(nu, cphi, sphi, cth, sth, z, z_ref, theta, theta_ref, vehicle, ctrl, work, out):
    """Fore and aft thrust (out, 2) of eq. (32) on the reduced (u, w, q) model; returns V_2 of eq. (29).

    With R(theta) of eq. (16), e = R^T [0, z - z_ref, theta - theta_ref] (eq. 19, errors clipped),
    eta_ref_dot = [x_dot, 0, 0] for constant references (eq. 20), eta_ref_ddot keeps only its S R v_r
    part (docs/conventions.md), and delta is constant.

    The derivative of e in eq. (27)/(32) is that of the clipped error: a clipped component is constant, so
    its rate is zero (z_dot and q enter only while |z - z_ref| and |theta - theta_ref| lie inside their
    bounds). With the unclipped rate the law brakes against a depth change that does not change the
    clipped error, and climbs at (1 + k_alpha2 k_e) e_max / (M_w k_e + k_alpha2) = 0.073 m/s on MARES instead
    of (k_e + 1 / k_alpha2) e_max = 0.30 m/s (the mechanism in mares.gains.toml, [depth_backstepping]).
    """
    acceleration, extra = work[4], work[5]
    k_e, k_alpha = ctrl[Gain.BS_K_E], ctrl[Gain.BS_K_ALPHA2]
    c, s = np.cos(theta), np.sin(theta)
    u, w, q = nu[0], nu[2], nu[4]
    raw_z, raw_theta = z - z_ref, wrap_angle(theta - theta_ref)
    error_z = clip(raw_z, ctrl[Gain.BS_MAX_Z])
    error_theta = clip(raw_theta, ctrl[Gain.BS_MAX_THETA])
    e0, e1, e2 = -s * error_z, c * error_z, error_theta  # e = R^T (eta - eta_ref)
    x_dot = c * u + s * w  # eta_dot = R v_r
    z_dot = -s * u + c * w
    # the rates of the clipped errors: zero while clipped
    error_z_dot = z_dot if abs(raw_z) < ctrl[Gain.BS_MAX_Z] else 0.0
    error_theta_dot = q if abs(raw_theta) < ctrl[Gain.BS_MAX_THETA] else 0.0
    # R^T eta_ref_dot, with eta_ref_dot = [x_dot, 0, 0]
    r0, r1 = c * x_dot, s * x_dot
    # -S R^T eta_ref_dot + R^T eta_ref_ddot - k_e (-S e + R^T (d/dt of the clipped errors)),
    # S = [[0, q, 0], [-q, 0, 0], 0]
    ref_ddot = q * z_dot
    acceleration[0] = -q * r1 + c * ref_ddot - k_e * (-q * e1 + (-s * error_z_dot))
    acceleration[1] = q * r0 + s * ref_ddot - k_e * (q * e0 + c * error_z_dot)
    acceleration[2] = -k_e * error_theta_dot
    # alpha_2 = v_r - R^T eta_ref_dot + k_e e - delta (eq. 26, 28)
    a0 = u - r0 + k_e * e0 - ctrl[Gain.BS_DELTA]
    a1 = w - r1 + k_e * e1 - ctrl[Gain.BS_DELTA + 1]
    a2 = q + k_e * e2 - ctrl[Gain.BS_DELTA + 2]
    extra[0] = -e0 - k_alpha * a0
    extra[1] = -e1 - k_alpha * a1
    extra[2] = -e2 - k_alpha * a2
    reduced_model_thrust(z, nu, cphi, sphi, cth, sth, 0, 2, 4, acceleration, extra, Gain.M_VERTICAL, Gain.PINV_VERTICAL,
                         vehicle, ctrl, work, out)
    kinetic = 0.0
    alpha = (a0, a1, a2)
    for row in range(3):
        for col in range(3):
            kinetic += alpha[row] * ctrl[Gain.M_VERTICAL + 3 * row + col] * alpha[col]
    return 0.5 * (e0 * e0 + e1 * e1 + e2 * e2) + 0.5 * kinetic
