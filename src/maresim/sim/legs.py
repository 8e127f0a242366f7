"""A mission leg as flown: its modes, its geometry and when it ran.

The report knows no physics and no mission file: a run hands it one ``LegInfo`` per leg flown, next to
the tick log, and the metrics and figures are computed from the two alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.vertical_modes import VERTICAL_MODES  # labels of the mode columns
from ..guidance import PHASE_NAMES as GUIDANCE_PHASES  # labels of the guidance_phase column
from ..guidance.goto import DEFAULT_TOLERANCE as DEFAULT_GOTO_TOLERANCE  # noqa: F401  (for the report)
from ..guidance.registry import HORIZONTAL_MODES


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class LegInfo:
    """One leg as flown.

    ``index`` is the value of the log's ``leg`` column during the leg. ``geometry`` is what the
    horizontal mode's ``geometry`` gives (maresim.guidance.registry), in the earth frame (x north, y
    east, metres): for a line ``{"start": (x, y), "end": (x, y)}``; for a circle ``{"center": (x, y),
    "radius": r, "direction": "ccw" | "cw"}`` (counter-clockwise as seen on a north-up map); for a goto
    ``{"target": (x, y), "tolerance": d}``; for waypoints ``{"points": [[x, y], ...], "law": ..., ...}``; for rows
    the survey's keys and its points; ``{}`` for a mode without one. ``until`` is
    the leg's end conditions as given (``{"time": 300.0}``, ``{"laps": 3}``, ...). ``start_time`` and
    ``end_time`` are in seconds of the log's ``t``; ``end_condition_met`` is False when the leg was cut
    short (by ``max_time`` or a safety rule).
    """

    index: int
    name: str
    vertical_mode: str
    horizontal_mode: str
    geometry: dict
    until: dict
    start_time: float
    end_time: float
    end_condition_met: bool

    def __post_init__(self) -> None:
        if self.vertical_mode not in VERTICAL_MODES:
            raise ValueError(f"leg {self.index} ({self.name}): vertical_mode = {self.vertical_mode!r}: "
                             f"must be one of {', '.join(VERTICAL_MODES)}")
        if self.horizontal_mode not in HORIZONTAL_MODES:
            raise ValueError(f"leg {self.index} ({self.name}): horizontal_mode = {self.horizontal_mode!r}: "
                             f"must be one of {', '.join(HORIZONTAL_MODES)}")

    @property
    def duration(self) -> float:
        return float(self.end_time) - float(self.start_time)


def leg_mask(leg_column: np.ndarray, leg: LegInfo) -> np.ndarray:
    """The ticks of ``leg``: the rows whose ``leg`` column equals its index."""
    return np.asarray(leg_column) == leg.index
