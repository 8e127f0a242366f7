"""The Lyapunov velocity controllers of section III.A (vertical, eq. 5-13) and III.B (horizontal, eq. 14).

On a reduced model (rows and columns ``dof`` of eq. 4, the rest of nu set to zero) with the
controllers' nominal parameters, eq. (12) with v_ref_dot = 0 (docs/conventions.md):

    f_p = P^+ [ (C(nu) + D(nu)) nu + g(eta) - k_e M e ],   e = v_r - v_ref,

so that V = 1/2 e^T e obeys V_dot = -2 k_e V on the nominal model. Errors are clipped to their
saturations before they enter the law; V is reported for the unclipped error.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from ..model.dynamics import coriolis_vector, damping_vector, restoring_vector
from .gains import Gain


@inline_kernel
def clip(value, limit):
    """value limited to [-limit, limit]."""
    return min(max(value, -limit), limit)


@inline_kernel
def reduced_model_thrust(depth, nu, cphi, sphi, cth, sth, dof0, dof1, dof2, acceleration, extra, mass_offset, pinv_offset,
                         vehicle, ctrl, work, out):
    """out (2) = P^+ [(C + D) nu + g + M a + extra] on the reduced model of indices (dof0, dof1, dof2).

    This is the common form of eq. (12) (a = -k_e e, extra = 0) and eq. (32). ``work`` is a (4, 6)
    scratch array.
    """
    reduced = work[0]
    coriolis = work[1]
    damping = work[2]
    restoring = work[3]
    for i in range(6):
        reduced[i] = 0.0
    reduced[dof0], reduced[dof1], reduced[dof2] = nu[dof0], nu[dof1], nu[dof2]
    coriolis_vector(reduced, vehicle, coriolis)
    damping_vector(reduced, vehicle, damping)
    restoring_vector(depth, cphi, sphi, cth, sth, vehicle, restoring)
    f0 = 0.0
    f1 = 0.0
    for row in range(3):
        dof = dof0 if row == 0 else (dof1 if row == 1 else dof2)
        force = coriolis[dof] + damping[dof] + restoring[dof] + extra[row]
        for col in range(3):
            force += ctrl[mass_offset + 3 * row + col] * acceleration[col]
        f0 += ctrl[pinv_offset + row] * force
        f1 += ctrl[pinv_offset + 3 + row] * force
    out[0] = f0
    out[1] = f1


@inline_kernel
def vertical_velocity_control(depth, nu, cphi, sphi, cth, sth, w_ref, q_ref, control_w, vehicle, ctrl, work, out):
    """Fore and aft thrust (out, 2) for the references (w_ref, q_ref), eq. (12); returns V.

    With ``control_w`` false the heave error is left out (pitch-only control): e = [0, 0, q - q_ref].
    """
    acceleration, extra = work[4], work[5]
    raw_w = nu[2] - w_ref if control_w else 0.0
    raw_q = nu[4] - q_ref
    k_e = ctrl[Gain.VV_K_E]
    acceleration[0] = 0.0
    acceleration[1] = -k_e * clip(raw_w, ctrl[Gain.VV_MAX_W])
    acceleration[2] = -k_e * clip(raw_q, ctrl[Gain.VV_MAX_Q])
    extra[0], extra[1], extra[2] = 0.0, 0.0, 0.0
    reduced_model_thrust(depth, nu, cphi, sphi, cth, sth, 0, 2, 4, acceleration, extra, Gain.M_VERTICAL,
                         Gain.PINV_VERTICAL,
                         vehicle, ctrl, work, out)
    return 0.5 * (raw_w * raw_w + raw_q * raw_q)


@inline_kernel
def horizontal_velocity_control(depth, nu, cphi, sphi, cth, sth, u_ref, r_ref, vehicle, ctrl, work, out):
    """Port and starboard thrust (out, 2) for the references (u_ref, r_ref), eq. (14); returns V."""
    acceleration, extra = work[4], work[5]
    raw_u = nu[0] - u_ref
    raw_r = nu[5] - r_ref
    k_e = ctrl[Gain.VH_K_E]
    acceleration[0] = -k_e * clip(raw_u, ctrl[Gain.VH_MAX_U])
    acceleration[1] = 0.0
    acceleration[2] = -k_e * clip(raw_r, ctrl[Gain.VH_MAX_R])
    extra[0], extra[1], extra[2] = 0.0, 0.0, 0.0
    reduced_model_thrust(depth, nu, cphi, sphi, cth, sth, 0, 1, 5, acceleration, extra, Gain.M_HORIZONTAL,
                         Gain.PINV_HORIZONTAL,
                         vehicle, ctrl, work, out)
    return 0.5 * (raw_u * raw_u + raw_r * raw_r)
