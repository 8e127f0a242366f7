"""What the plan views draw of a leg, as plain data: its planned path as polylines and circles, its marked
points, and labels, in the earth frame (x north, y east; metres).

Every horizontal mode declares once, in its own module, how its leg's geometry (``LegInfo.geometry``, which
its ``Mode.geometry`` computes from the leg's mission record) becomes a :class:`PlanGeometry`
(``Mode.plan``), or that it has none (``NO_PLAN``: heading, velocity, external). Both plan views draw from
that one declaration and from nothing else: the matplotlib ``plan.png`` (maresim.report.mission_figures)
and the Foxglove export's ``/mission/plan`` (maresim.report.mcap_export). Neither names a mode.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

#: A point of the plan: (x north, y east), m.
Point2 = tuple[float, float]
#: What a marked point is, as the plan views style it: the first point of a path, a circle's centre, a goto
#: target, a waypoint of a path.
POINT_KINDS = ("start", "center", "target", "waypoint")
PointKind = Literal[POINT_KINDS]
#: A direction arrow is this fraction of the segment it sits on (a straight line: from 0.4 to 0.6 of it).
ARROW_FRACTION = 0.2
#: A circle's direction arrow spans this angle about the centre (rad), centred on its northern point.
ARROW_ARC = 0.5
#: A circle drawn as a polyline (the Foxglove export has no circle) has this many chords.
RING_CHORDS = 72


def point2(value) -> Point2:
    """(north, east) as floats, from any pair (a tuple, or the list a JSON summary gives)."""
    north, east = value
    return float(north), float(east)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Polyline:
    """A planned path through ``points`` in the order flown; ``arrow``: its direction is marked halfway along."""

    points: tuple[Point2, ...]
    arrow: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(point2(point) for point in self.points))
        if len(self.points) < 2:
            raise ValueError(f"a plan's polyline needs at least two points; it has {len(self.points)}")

    def arrow_ends(self) -> tuple[Point2, Point2]:
        """(tail, head) of the direction arrow: on the segment at half the polyline's length, centred there,
        ARROW_FRACTION of that segment long and clipped to it."""
        lengths = [math.dist(a, b) for a, b in zip(self.points[:-1], self.points[1:])]
        half, walked = 0.5 * sum(lengths), 0.0
        for (a, b), length in zip(zip(self.points[:-1], self.points[1:]), lengths):
            if walked + length >= half and length > 0.0:
                centre = (half - walked) / length
                tail, head = max(centre - 0.5 * ARROW_FRACTION, 0.0), min(centre + 0.5 * ARROW_FRACTION, 1.0)
                return _between(a, b, tail), _between(a, b, head)
            walked += length
        return self.points[0], self.points[-1]  # every segment of length zero


def _between(a: Point2, b: Point2, fraction: float) -> Point2:
    return a[0] + fraction * (b[0] - a[0]), a[1] + fraction * (b[1] - a[1])


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Circle:
    """A circle of ``radius`` about ``center``: a path flown ``ccw`` (counter-clockwise on a north-up map) or
    ``cw``, or, with ``direction`` None, a boundary (a goto's tolerance)."""

    center: Point2
    radius: float
    direction: Literal["ccw", "cw"] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", point2(self.center))
        object.__setattr__(self, "radius", float(self.radius))
        if not self.radius > 0.0:
            raise ValueError(f"a plan's circle needs a positive radius; it has {self.radius!r}")

    @property
    def sense(self) -> float:
        """+1 counter-clockwise on the map (the angle from east towards north growing), -1 clockwise."""
        return -1.0 if self.direction == "cw" else 1.0

    def ring(self, chords: int = RING_CHORDS) -> tuple[Point2, ...]:
        """``chords`` + 1 points around it from its eastern point, closed, in its direction (a boundary ccw)."""
        (north, east), radius = self.center, self.radius
        angles = [self.sense * 2.0 * math.pi * k / chords for k in range(chords + 1)]
        return tuple((north + radius * math.sin(angle), east + radius * math.cos(angle)) for angle in angles)

    def arrow_ends(self) -> tuple[Point2, Point2] | None:
        """(tail, head) of the direction arrow, ARROW_ARC about the centre across its northern point, in its
        direction (ccw heads west there); None for a boundary."""
        if self.direction is None:
            return None
        (north, east), radius = self.center, self.radius
        ends = (0.5 * math.pi - self.sense * 0.5 * ARROW_ARC, 0.5 * math.pi + self.sense * 0.5 * ARROW_ARC)
        tail, head = ((north + radius * math.sin(angle), east + radius * math.cos(angle)) for angle in ends)
        return tail, head


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Point:
    """A marked point of the plan (its ``kind``: one of POINT_KINDS)."""

    at: Point2
    kind: PointKind

    def __post_init__(self) -> None:
        object.__setattr__(self, "at", point2(self.at))
        if self.kind not in POINT_KINDS:
            raise ValueError(f"a plan's point kind = {self.kind!r}: must be one of {', '.join(POINT_KINDS)}")


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Label:
    """A note written at a point of the plan (a row's number)."""

    at: Point2
    text: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "at", point2(self.at))


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class PlanGeometry:
    """What the plan views draw of one leg; at least one polyline, circle or point."""

    polylines: tuple[Polyline, ...] = ()
    circles: tuple[Circle, ...] = ()
    points: tuple[Point, ...] = ()
    labels: tuple[Label, ...] = ()

    def __post_init__(self) -> None:
        for name in ("polylines", "circles", "points", "labels"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not (self.polylines or self.circles or self.points):
            raise ValueError("a plan geometry draws something: a polyline, a circle or a point")

    @property
    def anchor(self) -> Point2:
        """Where the leg's name is written: the first point of its first polyline, else its first marked point,
        else the centre of its first circle."""
        if self.polylines:
            return self.polylines[0].points[0]
        return self.points[0].at if self.points else self.circles[0].center

    @property
    def arrows(self) -> tuple[tuple[Point2, Point2], ...]:
        """(tail, head) of every direction arrow: the polylines' that have one, then the circles' paths'."""
        ends = [line.arrow_ends() for line in self.polylines if line.arrow]
        return tuple(ends + [end for end in (circle.arrow_ends() for circle in self.circles) if end is not None])


class NoPlan:
    """The declaration of a mode whose legs have no plan geometry (they fly no planned path)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "NO_PLAN"


#: ``Mode(plan=NO_PLAN)``: the mode draws nothing on the plan views, on purpose.
NO_PLAN = NoPlan()
