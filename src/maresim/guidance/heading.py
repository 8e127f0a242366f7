"""Heading hold at a given speed, r_ref = -K_psi wrap(psi - psi_ref); and the horizontal mode ``heading``."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..control.gains import Gain
from ..control.leg_blocks import HorizontalFields
from ..control.mode import Mode
from ..control.plan_geometry import NO_PLAN
from ..control.velocity import clip
from ..layout import Layout
from ..model.kinematics import wrap_angle
from ..model.state import State
from ..validation import HEADING as HEADING_RANGE  # HeadingLeg.HEADING is its slot
from ..validation import Real
from ..validation import record as _record
from . import NO_PHASE


@inline_kernel
def heading_rate_reference(psi, psi_ref, gain, ctrl):
    """r_ref = -gain wrap(psi - psi_ref), limited to the gains' max_r_ref."""
    return clip(-gain * wrap_angle(psi - psi_ref), ctrl[Gain.MAX_R_REF])


@inline_kernel
def heading_hold(psi, psi_ref, ctrl):
    return heading_rate_reference(psi, psi_ref, ctrl[Gain.HEADING_K_PSI], ctrl)


@_record
class HorizontalHeading:
    """Hold a heading (deg, 0 = north, 90 = east) at surge speed u (m/s)."""

    mode: Literal["heading"] = "heading"
    heading_deg: Real
    u: Real


class HeadingLeg(HorizontalFields):
    """The heading leg's fields (m/s, rad)."""

    SPEED = 1
    HEADING = 1


FIELDS = Layout.of("heading leg", HeadingLeg)


@inline_kernel
def heading_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    return (leg[HeadingLeg.SPEED], heading_hold(nav[State.PSI], leg[HeadingLeg.HEADING], ctrl),
            leg[HeadingLeg.HEADING], np.nan, NO_PHASE)


MODE = Mode(name="heading", record=HorizontalHeading, fields=FIELDS, kernel=heading_references, guided=True,
            gains_section="heading", ranges={"heading_deg": HEADING_RANGE},
            pack=lambda part: {"SPEED": part.u, "HEADING": math.radians(part.heading_deg)}, plan=NO_PLAN)
