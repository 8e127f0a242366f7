"""The measured figures of the paper's experiments (section IV, figs. 13-19), from flown missions.

Each function takes ``flown``, a flown mission: anything with a tick ``log``, its ``legs`` (``LegInfo``)
and ``max_force``, such as :class:`~maresim.flight.mission_run.MissionResult`. Every figure is measured on
the true state: position, depth and attitude are the plant's, and the path errors are recomputed from
the true position and the leg's geometry (:func:`true_path_error`), so that they stay the truth when the
controllers fly on estimates of the position. A figure that is undefined (a line never converged, a
circle never reached) is NaN. The acceptance tests (``tests/test_paper_missions.py``) and ``maresim
reproduce`` both measure through this module.

- A (figs. 13-14): :func:`vertical_figures`, dive to the depth and the pitch steps held there;
- B (figs. 15-16): :func:`summary_line_figures`, the line leg's figures as ``summary.json`` has them
  (``time_to_converge``, ``cross_track_rms``, ``cross_track_max``: docs/missions.md, "The summary's figures
  of a path"), which the report gives; :func:`line_figures`, the acceptance tests' settled window;
- fig. 17: :func:`cross_track_along_path` and :func:`largest_spread`, the speeds compared in space;
- C (fig. 18): :func:`circle_figures`, the radial error in proximity;
- D (fig. 19): :func:`station_figures`, the hold against the current and the heading into it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..sim.log import TickLog
from ..sim.legs import GUIDANCE_PHASES, LegInfo, leg_mask
from .metrics import leg_path_error, wrap_angles
from .metrics import saturated_fraction as _saturated_fraction

#: Depth band of experiment A: the depth is settled once |z - z_ref| stays within it (m).
DEPTH_BAND = 0.05
#: Depth RMS and max of experiment A are taken from this long after the dive ends (s).
DEPTH_STEADY_AFTER = 10.0
#: A pitch step of experiment A is settled once |theta - theta_ref| stays within this (deg).
PITCH_BAND_DEG = 0.5
#: The remaining pitch error of a step is its largest from this long into the step on (s).
PITCH_FINAL_AFTER = 25.0
#: A line is converged from the tick after which |cross-track| stays within this (m).
LINE_CONVERGENCE = 1.0
#: The steady cross-track figures of a line are taken from this long after convergence (s).
LINE_STEADY_AFTER = 100.0
#: Fig. 17 compares the cross-track curves over this much distance travelled (m), on this grid.
LINE_SPEEDS_GRID = np.linspace(0.0, 250.0, 501)
#: The hold of experiment D is measured from this long after first reaching proximity (s).
HOLD_AFTER = 60.0


def _proximity(log: TickLog) -> np.ndarray:
    labels = log.categories.get("guidance_phase", GUIDANCE_PHASES)
    return log["guidance_phase"] == labels.index("proximity")


def saturated_fraction(flown, mask: np.ndarray | None = None) -> float:
    """The fraction of the ticks (in ``mask``, or all) in which a commanded thrust exceeds its limit."""
    log = flown.log
    mask = np.ones(len(log), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    fraction = _saturated_fraction(log, mask, flown.max_force)
    return math.nan if fraction is None else fraction


def true_path_error(log: TickLog, legs: Sequence[LegInfo]) -> np.ndarray:
    """The log's ``cross_track`` recomputed from the true position and each leg's geometry.

    A line leg gives the signed cross-track distance e_d of eq. (43) (positive right of the line), a
    circle leg the radial error d - r_c (eq. 56 unsigned), a goto leg the distance to the target (eq.
    58); other ticks keep the log's value. Ticks where the log has none (NaN: the final state) stay NaN.
    On a run flown on the true state this equals the log's column.
    """
    error = np.array(log["cross_track"], dtype=float)
    for leg in legs:
        rows = leg_mask(log["leg"], leg) & np.isfinite(error)
        error[rows] = leg_path_error(log["x"][rows], log["y"][rows], leg, error[rows])
    return error


def distance_to(log: TickLog, point: Sequence[float]) -> np.ndarray:
    """The horizontal distance from the true position to ``point`` (x, y) at every tick (m)."""
    return np.hypot(log["x"] - float(point[0]), log["y"] - float(point[1]))


def _settled_from(times: np.ndarray, outside: np.ndarray) -> float:
    """The time of the first sample after the last one ``outside``; the first sample's if none is, NaN
    if the last sample is outside."""
    misses = np.flatnonzero(outside)
    if not misses.size:
        return float(times[0]) if times.size else math.nan
    return float(times[misses[-1] + 1]) if misses[-1] + 1 < times.size else math.nan


# --- A: vertical motion (figs. 13-14) --------------------------------------------------------------

def vertical_figures(flown) -> dict:
    """Experiment A (figs. 13-14): the dive (leg 0) to the depth, then the pitch steps held there.

    ``dive_time``: end of the dive (s); ``overshoot``: deepest excursion below the depth after it (m);
    ``settle_5cm``: time after the dive from which |z - z_ref| stays within ``DEPTH_BAND``;
    ``depth_rms``, ``depth_max`` from ``DEPTH_STEADY_AFTER`` on; per pitch step (legs 2 on)
    ``pitch_settle`` (s into the step from which the error stays within ``PITCH_BAND_DEG``),
    ``pitch_final_error`` (largest |error| from ``PITCH_FINAL_AFTER`` into the step, deg) and
    ``pitch_steps_deg`` (the reference before and after the step).
    """
    log, legs = flown.log, flown.legs
    t, z = log.t, log["z"]
    switch = legs[1].start_time
    after = np.flatnonzero(t >= switch)
    depth = float(log["z_ref"][after[0]])
    outside = np.abs(z[after] - depth) > DEPTH_BAND
    steady = t >= switch + DEPTH_STEADY_AFTER
    pitch_error = np.degrees(log["theta"] - log["theta_ref"])
    theta_ref = np.degrees(log["theta_ref"])
    settle, final_error, steps = [], [], []
    for leg in legs[2:]:
        inside = (t >= leg.start_time) & (t < leg.end_time)
        since = t[inside] - leg.start_time
        late = np.flatnonzero(np.abs(pitch_error[inside]) > PITCH_BAND_DEG)
        if not late.size:
            settle.append(0.0)
        else:
            settle.append(float(since[late[-1] + 1]) if late[-1] + 1 < since.size else math.nan)
        final = np.abs(pitch_error[inside][since >= PITCH_FINAL_AFTER])
        final_error.append(float(final.max()) if final.size else math.nan)
        before = theta_ref[t < leg.start_time]
        steps.append((float(before[-1]) if before.size else math.nan,
                      float(theta_ref[inside][0]) if since.size else math.nan))
    return {
        "depth": depth,
        "dive_time": legs[0].end_time,
        "overshoot": float((z[after] - depth).max()),
        "settle_5cm": _settled_from(t[after], outside) - switch if outside.any() else 0.0,
        "depth_rms": float(np.sqrt(np.mean((z[steady] - depth) ** 2))),
        "depth_max": float(np.abs(z[steady] - depth).max()),
        "pitch_settle": settle,
        "pitch_final_error": final_error,
        "pitch_steps_deg": steps,
    }


# --- B: line following (figs. 15-17) ---------------------------------------------------------------

#: The figures of a line leg the report gives, by their names in summary.json (docs/missions.md).
SUMMARY_LINE_FIGURES = ("time_to_converge", "cross_track_rms", "cross_track_max")


def summary_line_figures(flown) -> dict[str, float]:
    """The figures of ``flown``'s line leg as its ``summary.json`` has them (``SUMMARY_LINE_FIGURES``), from
    the run's own leg figures (maresim.report.metrics, every tick, the true vehicle's error on a run flown
    on fixes); NaN for a figure that is ``null`` there (the line never came within 1 m)."""
    index = next(position for position, leg in enumerate(flown.legs) if leg.horizontal_mode == "line")
    figures = flown.leg_figures.figures(flown.legs)[index]
    return {name: math.nan if figures[name] is None else float(figures[name]) for name in SUMMARY_LINE_FIGURES}


class LineFigures(NamedTuple):
    """The acceptance tests' figures of experiment B (figs. 15-16), on the true cross-track error of the line:
    not the summary's (those are :func:`summary_line_figures`), a settled window after staying within
    ``tolerance`` for good."""

    time_settled: float  # s: from then on |cross-track| stays within the tolerance
    settled_cross_track_rms: float  # m, from LINE_STEADY_AFTER after time_settled
    settled_cross_track_max: float  # m, the same window
    cross_track: np.ndarray  # m, every tick but the final state


def line_figures(flown, tolerance: float = LINE_CONVERGENCE) -> LineFigures:
    """Convergence to the line within ``tolerance`` and the steady cross-track error after it (fig. 15)."""
    cross = true_path_error(flown.log, flown.legs)[:-1]
    t = flown.log.t[:-1]
    converged = _settled_from(t, np.abs(cross) > tolerance)
    steady = t >= converged + LINE_STEADY_AFTER
    if not np.any(steady):
        return LineFigures(converged, math.nan, math.nan, cross)
    return LineFigures(converged, float(np.sqrt(np.mean(cross[steady] ** 2))), float(np.abs(cross[steady]).max()),
                       cross)


def distance_travelled(log: TickLog) -> np.ndarray:
    """The length of the true horizontal path from the start to every tick (m)."""
    steps = np.hypot(np.diff(log["x"]), np.diff(log["y"]))
    return np.concatenate([[0.0], np.cumsum(steps)])


def cross_track_along_path(flown, grid: np.ndarray = LINE_SPEEDS_GRID) -> np.ndarray:
    """Fig. 17: the true cross-track error against the distance travelled, sampled on ``grid`` (m)."""
    cross = true_path_error(flown.log, flown.legs)
    travelled = distance_travelled(flown.log)
    return np.interp(grid, travelled[:-1], np.nan_to_num(cross[:-1]))


def largest_spread(curves: Sequence[np.ndarray]) -> np.ndarray:
    """Fig. 17: the spread (largest minus smallest) of the curves at each grid point."""
    return np.max(curves, axis=0) - np.min(curves, axis=0)


# --- C: circle following (fig. 18) -----------------------------------------------------------------

class CircleFigures(NamedTuple):
    """Experiment C (fig. 18), from the first tick in proximity of the circle on."""

    radial_rms: float  # m, true distance to the centre minus the radius
    radial_max: float  # m
    proximity_fraction: float  # of those ticks in the proximity phase
    depth_rms: float  # m, against z_ref


def time_to_proximity(flown) -> float:
    """The time of the first tick in the proximity phase (s), NaN if never."""
    reached = np.flatnonzero(_proximity(flown.log))
    return float(flown.log.t[reached[0]]) if reached.size else math.nan


def circle_figures(flown) -> CircleFigures:
    """The radial error of the circle from the first tick in proximity on (fig. 18)."""
    log = flown.log
    proximity, radial = _proximity(log)[:-1], true_path_error(log, flown.legs)[:-1]
    depth_error = (log["z"] - log["z_ref"])[:-1]
    reached = np.flatnonzero(proximity)
    if not reached.size:
        return CircleFigures(math.nan, math.nan, 0.0, math.nan)
    first = int(reached[0])
    return CircleFigures(float(np.sqrt(np.mean(radial[first:] ** 2))), float(np.abs(radial[first:]).max()),
                         float(np.mean(proximity[first:])), float(np.sqrt(np.mean(depth_error[first:] ** 2))))


# --- D: immobilization (fig. 19) -------------------------------------------------------------------

class StationFigures(NamedTuple):
    """Experiment D (fig. 19): the hold from ``HOLD_AFTER`` after first reaching proximity."""

    time_to_proximity: float  # s, NaN if never
    distance: np.ndarray  # m, true distance to the target over the hold
    heading_error: np.ndarray  # deg, psi minus the heading into the current, over the hold

    @property
    def hold_rms(self) -> float:
        return float(np.sqrt(np.mean(self.distance ** 2))) if self.distance.size else math.nan

    @property
    def hold_p95(self) -> float:
        return float(np.percentile(self.distance, 95)) if self.distance.size else math.nan

    @property
    def hold_max(self) -> float:
        return float(self.distance.max()) if self.distance.size else math.nan

    @property
    def mean_heading_error(self) -> float:
        return float(self.heading_error.mean()) if self.heading_error.size else math.nan

    @property
    def max_heading_error(self) -> float:
        return float(np.abs(self.heading_error).max()) if self.heading_error.size else math.nan


def into_current_heading(log: TickLog) -> np.ndarray:
    """The heading that faces into the current at every tick, atan2(v_fy, v_fx) + pi (eq. 64, rad).

    A tick without a logged current (the final state) takes the previous tick's.
    """
    heading = np.arctan2(log["current_y"], log["current_x"]) + np.pi
    known = np.isfinite(heading)
    if known.any() and not known.all():
        last_known = np.maximum.accumulate(np.where(known, np.arange(heading.size), 0))
        heading = heading[last_known]
    return heading


def station_figures(flown) -> StationFigures:
    """The hold of the goto leg's target against the current, and the heading into it (fig. 19)."""
    log = flown.log
    t = log.t
    reached = time_to_proximity(flown)
    target = next(leg.geometry["target"] for leg in flown.legs if leg.horizontal_mode == "goto")
    holding = t >= reached + HOLD_AFTER  # all False when never reached (NaN)
    distance = distance_to(log, target)[holding]
    heading_error = np.degrees(wrap_angles(log["psi"][holding] - into_current_heading(log)[holding]))
    return StationFigures(reached, distance, heading_error)


# --- the estimator, when the log has it ------------------------------------------------------------

def has_estimate(log: TickLog) -> bool:
    """Whether the run flew on an estimate: positioning on, so x_est and y_est hold values (NaN otherwise)."""
    return bool(np.any(np.isfinite(log["x_est"]) & np.isfinite(log["y_est"])))


def estimate_error_rms(log: TickLog, after: float = 0.0) -> float:
    """RMS of the horizontal distance between estimate and truth from ``after`` s on; NaN without one."""
    if not has_estimate(log):
        return math.nan
    window = (log.t >= after) & np.isfinite(log["x_est"]) & np.isfinite(log["y_est"])
    error = np.hypot(log["x_est"] - log["x"], log["y_est"] - log["y"])[window]
    return float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan


def fixes(log: TickLog, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The acoustic fixes in the log (in the ticks of ``mask``), as ``{status: (n, 2) array of (x, y)}``,
    keyed by the labels of ``fix_status`` (accepted, rejected, ...). Empty when no fix arrived."""
    x, y = log["fix_x"], log["fix_y"]
    arrived = np.isfinite(x) & np.isfinite(y)
    if mask is not None:
        arrived &= np.asarray(mask, dtype=bool)
    codes = log["fix_status"]
    groups = {}
    for code, label in enumerate(log.categories["fix_status"]):
        rows = arrived & (codes == code)
        if rows.any():
            groups[label] = np.column_stack([x[rows], y[rows]])
    return groups


__all__ = [
    "CircleFigures", "LineFigures", "StationFigures", "circle_figures", "cross_track_along_path",
    "distance_to", "distance_travelled", "estimate_error_rms", "fixes", "has_estimate", "into_current_heading",
    "largest_spread", "line_figures", "saturated_fraction", "station_figures", "summary_line_figures",
    "time_to_proximity", "true_path_error", "vertical_figures",
]
