"""Horizontal mode ``velocity``: the leg's own surge and yaw-rate references, straight to the
horizontal velocity controller (eq. 14). Also what a leg without a horizontal part flies (u = r = 0)."""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..control.leg_blocks import HorizontalFields
from ..control.mode import Mode
from ..control.plan_geometry import NO_PLAN
from ..layout import Layout
from ..validation import TURN_RATE, Real
from ..validation import record as _record
from . import NO_PHASE


@_record
class HorizontalVelocity:
    """Direct references for the horizontal velocity controller: surge u (m/s) and yaw rate r (rad/s)."""

    mode: Literal["velocity"] = "velocity"
    u: Real = 0.0
    r: Real = 0.0


class VelocityLeg(HorizontalFields):
    """The velocity leg's fields (m/s, rad/s)."""

    SPEED = 1
    YAW_RATE = 1


FIELDS = Layout.of("velocity leg", VelocityLeg)


@inline_kernel
def velocity_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    return leg[VelocityLeg.SPEED], leg[VelocityLeg.YAW_RATE], np.nan, np.nan, NO_PHASE


MODE = Mode(name="velocity", record=HorizontalVelocity, fields=FIELDS, kernel=velocity_references,
            ranges={"r": TURN_RATE}, pack=lambda part: {"SPEED": part.u, "YAW_RATE": part.r}, plan=NO_PLAN)
