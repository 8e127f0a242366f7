"""The horizontal modes a leg may fly, one line each; a mode's code is its position here.

Every entry is a :class:`~maresim.control.mode.Mode` declared in its own module. Its kernel has the
argument order ``(nav, leg, leg_data, memory, current, dt, ctrl, external)`` (``leg_data``: the mission's
leg data table, where a leg's row points to its variable part: maresim.control.leg_blocks) and returns
``(u_ref, r_ref, psi_ref, path_error, phase)`` (NaN where a mode has no such figure). To add a mode, write
its module (with its plan geometry, or ``plan=NO_PLAN``: maresim.control.plan_geometry) and add it below;
the mission schema, the leg table, the loop's dispatch, the summary and both plan views follow.
"""

from __future__ import annotations

from ..compiled import generated_switch
from ..control.mode import check_plans, registry_codes
from ..control.plan_geometry import NoPlan, PlanGeometry
from . import circle, external, goto, heading, line, los, rows, velocity, waypoints

HORIZONTAL = (
    velocity.MODE,
    heading.MODE,
    line.MODE,
    circle.MODE,
    goto.MODE,
    external.MODE,
    los.MODE,
    waypoints.MODE,
    rows.MODE,
)
check_plans(HORIZONTAL)  # each declares what the plan views draw of its legs, or NO_PLAN
#: {name: code}, and the names in code order (the labels of the log's horizontal_mode column).
HORIZONTAL_CODES = registry_codes(HORIZONTAL)
HORIZONTAL_MODES = tuple(HORIZONTAL_CODES)
#: By name.
BY_NAME = {mode.name: mode for mode in HORIZONTAL}


def leg_plan(horizontal_mode: str, geometry) -> PlanGeometry | None:
    """What both plan views draw of a leg of ``horizontal_mode`` whose LegInfo.geometry is ``geometry``: its
    mode's declared plan; None for a mode declared with NO_PLAN, or a leg without geometry (``{}``)."""
    if horizontal_mode not in BY_NAME:
        raise ValueError(f"horizontal_mode = {horizontal_mode!r}: not a mode of this maresim ({', '.join(BY_NAME)})")
    plan = BY_NAME[horizontal_mode].plan
    if isinstance(plan, NoPlan) or not geometry:
        return None
    return plan(dict(geometry))


#: What a leg without a horizontal part flies (u = r = 0).
DEFAULT_HORIZONTAL = "velocity"

#: ``horizontal_references(code, nav, leg, leg_data, memory, current, dt, ctrl, external)``: the kernel of mode
#: ``code``; inlined into the controllers' tick, as vertical_thrust is (maresim.control.vertical_modes).
horizontal_references = generated_switch(
    "horizontal_references", tuple(mode.kernel for mode in HORIZONTAL),
    ("nav", "leg", "leg_data", "memory", "current", "dt", "ctrl", "external"), inline=True)
