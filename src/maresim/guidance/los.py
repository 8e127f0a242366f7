"""Horizontal mode ``los``: lookahead line-of-sight guidance along a line (Fossen, Handbook of Marine Craft
Hydrodynamics and Motion Control, 2011, eq. 10.73), an addition to the paper's laws of section III.

With e_d the cross-track error of line.py (positive to the right of the line) and Delta the lookahead
distance, the desired heading is psi_d = psi_l - atan(e_d / Delta): far from the line the vehicle heads
for it at nearly right angles, close to it along it, with no switching. The heading loop is the
heading mode's (r_ref = -K_psi wrap(psi - psi_d), gains section ``heading``). The guidance phase is
logged with the line gains' approach/proximity distances, for the report only. The leg has arrived once
past the end's normal, as a line leg.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..control.gains import LOOKAHEAD_RANGE, Gain, PathGain
from ..control.leg_blocks import HorizontalFields, Memory
from ..control.mode import Mode
from ..layout import Layout
from ..model.state import State
from ..validation import Positive, Real, Vector2
from ..validation import record as _record
from .heading import heading_rate_reference
from .line import cross_track_of, line_errors, plan_of_line
from .switching import next_phase


@_record
class HorizontalLos:
    """Follow the line from ``start`` to ``end`` (x north, y east; m) at surge speed u (m/s) by lookahead
    line of sight, ``lookahead`` metres ahead along the line."""

    mode: Literal["los"] = "los"
    start: Vector2
    end: Vector2
    u: Real
    lookahead: Positive = 5.0


class LosLeg(HorizontalFields):
    """The los leg's fields (m/s, m)."""

    SPEED = 1
    START_X = 1
    START_Y = 1
    END_X = 1
    END_Y = 1
    LOOKAHEAD = 1


FIELDS = Layout.of("los leg", LosLeg)


@inline_kernel
def los_heading(psi_line, offset, lookahead):
    """psi_d = psi_l - atan(offset / lookahead): the aim point ``lookahead`` metres ahead on the line, for an
    offset e_d (LOS) or e_d + kappa y_int (integral LOS)."""
    return psi_line - np.arctan(offset / lookahead)


@inline_kernel
def los_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_d, e_d, phase) of a LOS leg."""
    cross, along, length, psi_line = line_errors(nav[State.X], nav[State.Y], leg[LosLeg.START_X], leg[LosLeg.START_Y],
                                                 leg[LosLeg.END_X], leg[LosLeg.END_Y])
    psi_ref = los_heading(psi_line, cross, leg[LosLeg.LOOKAHEAD])
    rate = heading_rate_reference(nav[State.PSI], psi_ref, ctrl[Gain.HEADING_K_PSI], ctrl)
    phase = next_phase(memory[Memory.PHASE], cross, ctrl[Gain.LINE + PathGain.PROXIMITY],
                       ctrl[Gain.LINE + PathGain.APPROACH])
    memory[Memory.PHASE] = phase
    if along >= length:
        memory[Memory.ARRIVED] = 1.0
    return leg[LosLeg.SPEED], rate, psi_ref, cross, phase


MODE = Mode(name="los", record=HorizontalLos, fields=FIELDS, kernel=los_references, guided=True,
            ends=("arrived",), metrics=("path",), gains_section="heading", ranges={"lookahead": LOOKAHEAD_RANGE},
            pack=lambda part: {"SPEED": part.u, "START_X": part.start[0], "START_Y": part.start[1],
                               "END_X": part.end[0], "END_Y": part.end[1], "LOOKAHEAD": part.lookahead},
            geometry=lambda part: {"start": tuple(part.start), "end": tuple(part.end)},
            path_error=cross_track_of, plan=plan_of_line)
