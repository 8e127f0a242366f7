"""What maresim knows of one mode of a leg, declared once in the mode's own module.

A leg flies a vertical mode (:mod:`maresim.control.vertical_modes`) and a horizontal mode
(:mod:`maresim.guidance.registry`). Each is one :class:`Mode`: its mission record, its fields in the leg
table, its memory, its compiled kernel, the figures its legs report, and, for the horizontal modes, the
geometry the report measures and the plan geometry both plan views draw (or NO_PLAN). The mission schema,
the leg table, the loop's dispatch, the summary and the plan views are derived from the registries; nothing
else names a mode.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Literal

from .plan_geometry import NoPlan, PlanGeometry
from ..layout import Layout

#: Who drives an external part: its velocity references (tracked by the paper's velocity controllers),
#: or its pair of thrusters directly.
ExternalControl = Literal["velocity", "thrust"]


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Mode:
    """One mode. ``kernel`` has the fixed argument order of its registry (see there); ``pack`` turns the
    mission record into the values of ``fields`` (SI units, radians, codes); ``memory`` is its block of
    the leg memory (cleared when a leg starts)."""

    name: str  # the mission file's ``mode``
    record: type  # the mission record of the part (``mode`` is its tag)
    fields: Layout
    pack: Callable[[Any], dict[str, Any]]
    kernel: Any
    memory: Layout | None = None
    metrics: tuple[str, ...] = ()  # the families of FIGURES its legs report (maresim.report.metrics)
    gains_section: str | None = None  # the section of the gains file the kernel reads
    # horizontal modes
    # the record -> its leg's variable-length part (floats) in the mission's leg data table, which the kernel
    # reads at the row's DATA_ADDRESS, DATA_SIZE (maresim.control.leg_blocks); None: the row holds it all
    data: Callable[[Any], Any] | None = None
    ranges: dict[str, Any] = dataclasses.field(default_factory=dict)  # plausible Range of a record's field
    guided: bool = False  # flies at a commanded u in (0, top speed]
    ends: tuple[str, ...] = ()  # end conditions it supports besides time and depth: "arrived", "laps"
    geometry: Callable[[Any], dict] | None = None  # the record -> LegInfo.geometry (earth frame, metres)
    path_error: Callable[..., Any] | None = None  # (x, y, geometry) -> the true path error along a track
    # LegInfo.geometry -> maresim.control.plan_geometry.PlanGeometry: what both plan views (plan.png and the
    # Foxglove export's /mission/plan) draw of a leg; NO_PLAN for a mode that has none. Every horizontal mode
    # declares one or the other (maresim.guidance.registry refuses it otherwise)
    plan: Callable[[dict], PlanGeometry] | NoPlan | None = None
    # (key, record, vehicle or None, gains or None) -> the problems of a part the types cannot state, each
    # "key.field = value: rule" (maresim.mission.loading calls it once the types pass)
    problems: Callable[..., list[str]] | None = None


    def __post_init__(self) -> None:
        declared = {"geometry": self.geometry, "path_error": self.path_error}
        if len({value is None for value in declared.values()}) > 1:
            given = ", ".join(name for name, value in declared.items() if value is not None)
            raise ValueError(f"mode {self.name}: a mode with a geometry declares its path error, one without "
                             f"neither; it has {given}")
        if self.plan is not None and (self.geometry is None) != isinstance(self.plan, NoPlan):
            raise ValueError(f"mode {self.name}: a mode with a geometry declares its plan (a function giving a "
                             f"PlanGeometry), one without it plan=NO_PLAN; it has geometry "
                             f"{'none' if self.geometry is None else 'declared'} and plan = {self.plan!r}")

    @property
    def figures(self) -> tuple[str, ...]:
        """The summary figures a leg of this mode reports, family by family."""
        return tuple(figure for family in self.metrics for figure in FIGURES[family])


#: The summary figures of each family of modes, as maresim.report.metrics computes them.
FIGURES = {
    "depth": ("depth_rms", "depth_max_abs", "depth_overshoot", "time_to_depth", "time_to_depth_settled"),
    "pitch": ("pitch_rms", "pitch_max_abs", "pitch_rms_deg", "pitch_max_abs_deg"),
    "path": ("time_to_converge", "cross_track_rms", "cross_track_max", "time_to_proximity", "proximity_fraction"),
    "circle": ("time_to_proximity", "radial_rms", "radial_max", "proximity_fraction", "laps"),
    "hold": ("time_to_proximity", "hold_rms", "hold_p95", "hold_max"),
    # per straight of a path (in order: a list each, one entry per segment or row) and per turn between two
    # straights, then the largest turn overshoot; the first three of each are the path figures per straight
    "segments": ("segment_time_to_converge", "segment_cross_track_rms", "segment_cross_track_max",
                 "turn_time", "turn_overshoot", "turn_overshoot_max"),
    "rows": ("row_time_to_converge", "row_cross_track_rms", "row_cross_track_max",
             "turn_time", "turn_overshoot", "turn_overshoot_max"),
    "survey": ("coverage", "swath", "points"),
}


def registry_codes(modes: tuple[Mode, ...]) -> dict[str, int]:
    """{mode name: its code}: the position in the registry, unique names checked."""
    names = [mode.name for mode in modes]
    if len(set(names)) != len(names):
        raise ValueError(f"a mode name is registered twice: {names}")
    return {name: code for code, name in enumerate(names)}


def check_plans(modes: tuple[Mode, ...]) -> None:
    """ValueError naming every mode of a horizontal registry that declares no plan geometry: each declares
    ``plan`` (what the plan views draw of its legs) or ``plan=NO_PLAN`` (none, on purpose), so that no mode is
    missing from plan.png or from the Foxglove export's /mission/plan by omission."""
    missing = [mode.name for mode in modes if mode.plan is None]
    if missing:
        raise ValueError(f"horizontal mode {', '.join(missing)}: declares no plan geometry; give its Mode "
                         f"plan=<geometry -> PlanGeometry> or plan=NO_PLAN (maresim.control.plan_geometry)")
