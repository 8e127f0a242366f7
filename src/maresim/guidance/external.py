"""Horizontal mode ``external``: u and r from the caller of a Simulation (``set_references``), tracked by
the paper's velocity controller; with ``control = "thrust"`` the caller sets the port and starboard
thrusts itself (``set_thrust``) and the loop skips the controller."""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..control.leg_blocks import External
from ..control.mode import ExternalControl, Mode
from ..control.plan_geometry import NO_PLAN
from ..layout import Layout
from ..validation import record as _record
from . import NO_PHASE


@_record
class HorizontalExternal:
    """References from the caller of a Simulation: u and r (``set_references``), or the port and
    starboard thrusts with ``control = "thrust"`` (``set_thrust``)."""

    mode: Literal["external"] = "external"
    control: ExternalControl = "velocity"


@inline_kernel
def external_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    return external[External.U], external[External.R], np.nan, np.nan, NO_PHASE


MODE = Mode(name="external", record=HorizontalExternal, fields=Layout("external leg"), kernel=external_references,
            pack=lambda part: {}, plan=NO_PLAN)
