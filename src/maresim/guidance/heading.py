"""Heading hold at a given speed: r_ref = -K_psi wrap(psi - psi_ref)."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..control.gains import HEADING_K_PSI, MAX_R_REF
from ..control.velocity import clip
from ..model.kinematics import wrap_angle


@inline_kernel
def heading_rate_reference(psi, psi_ref, gain, ctrl):
    """r_ref = -gain wrap(psi - psi_ref), limited to the gains' max_r_ref."""
    return clip(-gain * wrap_angle(psi - psi_ref), ctrl[MAX_R_REF])


@inline_kernel
def heading_hold(psi, psi_ref, ctrl):
    return heading_rate_reference(psi, psi_ref, ctrl[HEADING_K_PSI], ctrl)
