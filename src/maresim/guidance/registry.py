"""The horizontal modes a leg may fly, one line each; a mode's code is its position here.

Every entry is a :class:`~maresim.control.mode.Mode` declared in its own module. Its kernel has the
argument order ``(nav, leg, leg_data, memory, current, dt, ctrl, external)`` (``leg_data``: the mission's
leg data table, where a leg's row points to its variable part: maresim.control.leg_blocks) and returns
``(u_ref, r_ref, psi_ref, path_error, phase)`` (NaN where a mode has no such figure). To add a mode, write
its module and add it below; the mission schema, the leg table, the loop's dispatch, the summary and the
plan view follow.
"""

from __future__ import annotations

from ..compiled import generated_switch
from ..control.mode import registry_codes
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
#: {name: code}, and the names in code order (the labels of the log's horizontal_mode column).
HORIZONTAL_CODES = registry_codes(HORIZONTAL)
HORIZONTAL_MODES = tuple(HORIZONTAL_CODES)
#: By name.
BY_NAME = {mode.name: mode for mode in HORIZONTAL}
#: What a leg without a horizontal part flies (u = r = 0).
DEFAULT_HORIZONTAL = "velocity"

#: ``horizontal_references(code, nav, leg, leg_data, memory, current, dt, ctrl, external)``: the kernel of mode
#: ``code``.
horizontal_references = generated_switch(
    "horizontal_references", tuple(mode.kernel for mode in HORIZONTAL),
    ("nav", "leg", "leg_data", "memory", "current", "dt", "ctrl", "external"))
