"""Horizontal mode ``rows``: a boustrophedon (lawnmower) survey, flown as the waypoints of waypoints.py.

Row k (k = 0 .. count - 1) lies ``k spacing`` across from the first, which starts at ``origin`` and runs
``length`` metres along ``heading_deg``; the rows are stepped to the right of the first row
(``first_turn = "starboard"``) or to its left (``"port"``), and flown in turn, the even ones along the
heading and the odd ones back. The turn between two rows is the half circle of diameter ``spacing`` beyond
the row's end, generated as TURN_CHORDS chords: the waypoints are row 0's start and end, the turn's
points, row 1's start and end, and so on. The loader asks the half circle's radius ``spacing / 2`` for
at least R = u / heading.max_r_ref, the tightest turn the guidance may ask for (the vehicle's turning
ability); the chords' own turns then fit the switching rule of waypoints.py. The survey rectangle is the
one the rows span (``length`` by ``(count - 1) spacing``); the summary's ``coverage`` is the fraction of it within
``swath / 2`` of the true track (a sensor footprint ``swath`` metres wide across the track).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, Strict

from ..control.mode import Mode
from ..control.plan_geometry import Label, PlanGeometry
from ..validation import Positive, Range, Real, Vector2
from ..validation import record as _record
from . import waypoints
from .waypoints import Join, Law, pack_path, path_data, path_problems

#: The turn between rows, a half circle, is flown as this many chords.
TURN_CHORDS = 6
#: The most rows: two points each and TURN_CHORDS - 1 between two rows, within waypoints.MAX_POINTS.
MAX_ROWS = (waypoints.MAX_POINTS + TURN_CHORDS - 1) // (TURN_CHORDS + 1)
#: Plausible swath widths (docs/limits.md).
SWATH_RANGE = Range(0.0, 1_000.0, "m", "wider than any side-scan sonar's or camera's footprint", low_open=True)


@_record
class HorizontalRows:
    """Fly ``count`` rows ``length`` m long, ``spacing`` m apart, from ``origin`` along ``heading_deg``, stepping
    to ``first_turn``, at surge speed u (m/s) with ``law``; ``swath`` (m) is the width the coverage counts."""

    mode: Literal["rows"] = "rows"
    origin: Vector2
    heading_deg: Real
    length: Positive
    spacing: Positive
    count: Annotated[int, Strict(), Field(ge=1)]
    first_turn: Literal["starboard", "port"] = "starboard"
    u: Real
    law: Law = "paper"
    swath: Positive = 10.0
    join: Join = "first_point"


def row_frame(heading_deg: float, first_turn: str) -> tuple[np.ndarray, np.ndarray]:
    """The unit vectors (x north, y east) along the first row and across to the next: its right normal
    for ``first_turn = "starboard"``, its left for ``"port"``."""
    heading = math.radians(heading_deg)
    side = 1.0 if first_turn == "starboard" else -1.0
    return np.array([math.cos(heading), math.sin(heading)]), side * np.array([-math.sin(heading), math.cos(heading)])


def row_points(origin, heading_deg: float, length: float, spacing: float, count: int, first_turn: str) -> list:
    """The points of the rows in the order flown, [x, y] each: row 0's start and end, the turn's points,
    row 1's start and end, and so on.

    The turn from the end of one row to the start of the next is the half circle of diameter ``spacing``
    beyond the row's end, as TURN_CHORDS chords (the path turns 180 / TURN_CHORDS deg at each point)."""
    along, across = row_frame(heading_deg, first_turn)
    points: list = []
    for k in range(count):
        start = np.asarray(origin, dtype=float) + k * spacing * across
        forward = along if k % 2 == 0 else -along  # the direction row k is flown in
        first = start if k % 2 == 0 else start + length * along
        last = first + length * forward
        points.extend([first, last])
        if k + 1 < count:
            centre = last + 0.5 * spacing * across
            for j in range(1, TURN_CHORDS):
                angle = math.pi * j / TURN_CHORDS
                points.append(centre + 0.5 * spacing * (-math.cos(angle) * across + math.sin(angle) * forward))
    return [[float(value) for value in point] for point in points]


def row_segments(count: int) -> list[int]:
    """The path's segments that are the rows, in order (row k runs from point k (TURN_CHORDS + 1) to the next)."""
    return [k * (TURN_CHORDS + 1) for k in range(count)]


def _points(part) -> list:
    return row_points(part.origin, part.heading_deg, part.length, part.spacing, part.count, part.first_turn)


def geometry(part) -> dict:
    """The generated points, the law, the segments that are the rows (``row_segments``: segment k of the path
    runs from point k to k + 1; the others are the turns' chords), and the survey rectangle (corner, unit
    vectors along and across, sizes)."""
    along, across = row_frame(part.heading_deg, part.first_turn)
    return {"points": _points(part), "law": part.law, "join": part.join, "row_segments": row_segments(part.count),
            "origin": list(part.origin), "along": along.tolist(),
            "across": across.tolist(), "length": part.length, "width": (part.count - 1) * part.spacing,
            "swath": part.swath}


def problems(key: str, part, vehicle, gains) -> list[str]:
    """Rows within MAX_ROWS, turns within the vehicle's turning ability, and the path's rules."""
    found = []
    if part.count > MAX_ROWS:
        found.append(f"{key}.count = {part.count:,}: at most {MAX_ROWS:,} rows (two points each and {TURN_CHORDS - 1} "
                     f"in each turn, at most {waypoints.MAX_POINTS:,} points in a leg: docs/missions.md)")
    elif gains is not None and part.u > 0.0:
        radius = part.u / gains.heading.max_r_ref
        if part.count > 1 and part.spacing < 2.0 * radius:
            found.append(f"{key}.spacing = {part.spacing!r}: must be at least {2.0 * radius:.3g} m (the turn between "
                         f"rows is a half circle of diameter spacing; its radius must be at least u / "
                         f"heading.max_r_ref = {radius:.3g} m at u = {part.u:g} m/s: the vehicle's turning ability)")
        if not any(found):
            found.extend(path_problems(f"{key} (generated points)", _points(part), part.u, gains))
    return [problem for problem in found if problem]


def plan_of_rows(geometry: dict) -> PlanGeometry:
    """The path of waypoints.plan_of_path through the generated points (the rows and the turns between
    them), each row's first point labelled with its number, as the summary counts them (Mode.plan)."""
    path = waypoints.plan_of_path(geometry)
    points = geometry["points"]
    return dataclasses.replace(path, labels=[Label(at=points[start], text=f"row {k}")
                                             for k, start in enumerate(geometry["row_segments"])])


MODE = Mode(name="rows", record=HorizontalRows, fields=waypoints.FIELDS, memory=waypoints.MEMORY,
            kernel=waypoints.MODE.kernel, guided=True, ends=("arrived",), metrics=("path", "rows", "survey"),
            gains_section="ilos", pack=lambda part: pack_path(part.u, part.law, part.join),
            data=lambda part: path_data(_points(part)),
            ranges={"swath": SWATH_RANGE}, geometry=geometry, path_error=waypoints.path_error_of,
            plan=plan_of_rows, problems=problems)
