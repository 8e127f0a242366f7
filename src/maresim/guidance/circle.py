"""Circle following (section III.E, eq. 51-57), with the paper's law and an improved one.

Radial error d - r_c, with d the distance to the centre; e_d of eq. (56) is it signed by the
direction (ccw +1, cw -1). The bearing to the centre is atan2(y_c - y, x_c - x) (docs/conventions.md).
- approach (eq. 52-54): head for the centre from outside, away from it from inside;
- proximity (eq. 55-57): the course bearing +- pi/2 (ccw: +, as seen on a north-up map) with the
  law of eq. (57), gains scaled by eq. (50);
- ``law = feedforward`` adds what eq. (57) lacks: the turn rate -direction V_g / r_c of the circle,
  and a heading corrected for the current across the course (crab angle asin(c_cross / u)).
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel
from ..control.gains import CIRCLE as CIRCLE_GAINS
from ..control.gains import MAX_R_REF, PATH_APPROACH, PATH_K_PSI, PATH_PROXIMITY, PATH_SPEED
from ..control.velocity import clip
from . import APPROACH
from .heading import heading_rate_reference
from .line import path_following_rate
from .switching import next_phase

#: The circle laws a leg may name (``law``); a leg table stores the position in this tuple.
CIRCLE_LAWS = ("paper", "feedforward")
FEEDFORWARD_LAW = CIRCLE_LAWS.index("feedforward")
#: Largest crab angle the improved law asks for (sin of it), for currents close to the speed.
MAX_CRAB_SINE = 0.9


@kernel
def circle_guidance(x, y, psi, xc, yc, radius, direction, speed, law, current_x, current_y, phase, integral, dt,
                    ctrl):
    """One tick of circle following; returns (r_ref, psi_ref, radial error d - r_c, phase, integral)."""
    radial = np.hypot(xc - x, yc - y) - radius
    bearing = np.arctan2(yc - y, xc - x)
    new_phase = next_phase(phase, radial, ctrl[CIRCLE_GAINS + PATH_PROXIMITY], ctrl[CIRCLE_GAINS + PATH_APPROACH])
    ratio = speed / ctrl[CIRCLE_GAINS + PATH_SPEED]
    if new_phase == APPROACH:
        psi_ref = bearing if radial > 0.0 else bearing + np.pi
        rate = heading_rate_reference(psi, psi_ref, ratio * ctrl[CIRCLE_GAINS + PATH_K_PSI], ctrl)
        return rate, psi_ref, radial, new_phase, 0.0
    course = bearing + direction * 0.5 * np.pi
    psi_ref = course
    feedforward = 0.0
    if law == FEEDFORWARD_LAW:
        c, s = np.cos(course), np.sin(course)
        across = -current_x * s + current_y * c
        along = current_x * c + current_y * s
        crab_sine = clip(across / speed, MAX_CRAB_SINE)
        psi_ref = course - np.arcsin(crab_sine)
        ground_speed = max(speed * np.sqrt(1.0 - crab_sine * crab_sine) + along, 0.0)
        feedforward = -direction * ground_speed / radius
    rate, integral = path_following_rate(psi, psi_ref, direction * radial, speed, integral, dt, ctrl, CIRCLE_GAINS)
    return clip(rate + feedforward, ctrl[MAX_R_REF]), psi_ref, radial, new_phase, integral
