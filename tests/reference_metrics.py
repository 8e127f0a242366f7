"""The whole-log computation, kept as the reference of the streaming accumulator
(maresim.report.metrics.LegFiguresAccumulator): a verbatim copy of maresim/report/metrics.py before it
streamed, with its relative imports made absolute, and the path figures of issue 19 (line legs measured
from the first tick within CONVERGENCE_DISTANCE to the end; waypoints and rows legs straight by straight
with the turns apart) written anew from docs/missions.md, tick by tick, without the streaming code. Not
used by maresim itself.

Per-leg accuracy figures of a flown mission, computed from the tick log and the leg descriptions alone.

Every figure is a plain ``float`` (or ``int``, ``bool``, ``str``), and ``None`` where it is undefined
(no samples, never converged, never reached proximity), never NaN, so that the summary is JSON as it
stands. Times named ``time_to_*`` are seconds since the leg's ``start_time``. RMS is the root of the mean
square; "max" figures are of the absolute value. NaN samples (a reference the active mode does not
have) are left out of every figure.

The figures of one leg (``leg_metrics``):

always
    ``name``, ``index``, ``vertical_mode``, ``horizontal_mode``, ``start_time``, ``end_time``,
    ``duration`` (end - start, s), ``end_condition_met``, ``ticks`` (rows of the log in the leg) and
    ``saturated_fraction``: the fraction of the leg's ticks in which at least one thruster's commanded
    force exceeds its ``max_force`` by more than ``SATURATION_TOLERANCE`` in absolute value (the applied
    force was clamped); ``thrust_effort``: the RMS of the applied thrusts over their max_force, over the
    leg's ticks and the four thrusters.
depth legs (``vertical_mode == "depth"``), with the error e = z - z_ref
    ``depth_rms``, ``depth_max_abs`` over the ticks from ``SETTLING_TIME`` after the leg's start;
    ``depth_overshoot``: the largest excursion beyond z_ref on the far side from where the leg started,
    over the whole leg, 0.0 if none (see ``depth_overshoot``); ``time_to_depth``: the first tick with
    |e| <= ``DEPTH_TOLERANCE``; ``time_to_depth_settled``: the first tick from which |e| stays
    <= ``DEPTH_TOLERANCE`` to the end of the leg.
legs with a pitch reference (vertical mode depth, heave or pitch), e = wrap(theta - theta_ref)
    ``pitch_rms``, ``pitch_max_abs`` (rad) and ``pitch_rms_deg``, ``pitch_max_abs_deg`` over the ticks
    from ``SETTLING_TIME`` after the leg's start.
line legs, on the log's ``cross_track`` (the true error when flown on estimates)
    ``time_to_converge``: the first tick with |e| <= ``CONVERGENCE_DISTANCE``; ``cross_track_rms`` and
    ``cross_track_max`` from that tick to the end of the leg (None if it never came that close);
    ``time_to_proximity``: the first tick in the proximity phase; ``proximity_fraction``: the fraction of
    all the leg's ticks in the proximity phase.
waypoints and rows legs: see ``straight_figures``.
circle legs, from the first tick in the proximity phase on
    ``time_to_proximity``; ``radial_rms``, ``radial_max`` of |cross_track| (distance to the centre minus
    the radius); ``proximity_fraction``: the fraction of those ticks in the proximity phase; ``laps``:
    revolutions about the centre in the leg's direction, a float (2.5 is two and a half laps; negative
    when the vehicle went round the other way), from the unwrapped bearing of the vehicle seen from the
    centre, between the first proximity tick and the leg's last tick.
rows legs (family ``survey``)
    ``coverage``: the fraction of the survey rectangle (the one the rows span) within ``swath / 2`` of the
    true track, on a grid of ``COVERAGE_STEP``; ``swath`` (m); ``points``: the generated waypoints, [x, y]
    in the order flown.
goto legs, with d the horizontal distance from the vehicle to the target
    ``time_to_proximity``; ``hold_rms``, ``hold_p95`` (95th percentile, linear interpolation) and
    ``hold_max`` of d over the ticks from ``HOLD_SETTLING_TIME`` after the first proximity tick.
    Heading figures are not computed here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from maresim.model.vehicle import THRUSTER_NAMES

from maresim.sim.log import TickLog
from maresim.control.mode import FIGURES
from maresim.control.vertical_modes import BY_NAME as VERTICAL_BY_NAME
from maresim.guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from maresim.sim.legs import GUIDANCE_PHASES, LegInfo, leg_mask

#: Depth and pitch errors are measured from this long after a leg starts (s): the transient is left out.
SETTLING_TIME = 10.0
#: A depth is reached when |z - z_ref| is within this (m).
DEPTH_TOLERANCE = 0.05
#: A line is converged from the tick after which |cross_track| stays within this (m).
CONVERGENCE_DISTANCE = 1.0
#: Holding accuracy of a goto leg is measured from this long after first reaching proximity (s).
HOLD_SETTLING_TIME = 60.0
#: A commanded force counts as saturated when |f_cmd| > max_force + this (N).
SATURATION_TOLERANCE = 1e-9



def _number(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _rms(values: np.ndarray) -> float | None:
    return _number(np.sqrt(np.mean(np.square(values)))) if values.size else None


def _max_abs(values: np.ndarray) -> float | None:
    return _number(np.max(np.abs(values))) if values.size else None


def _since(t: np.ndarray, index: int | None, start: float) -> float | None:
    return None if index is None else _number(t[index] - start)


def _first(flags: np.ndarray) -> int | None:
    hits = np.flatnonzero(flags)
    return int(hits[0]) if hits.size else None


def _settles(flags: np.ndarray) -> int | None:
    """The first index from which ``flags`` is True to the end, None if its last entry is False."""
    if flags.size == 0 or not flags[-1]:
        return None
    misses = np.flatnonzero(~flags)
    return int(misses[-1]) + 1 if misses.size else 0


def wrap_angles(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi), element by element."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _code(log: TickLog, column: str, label: str, default: tuple[str, ...]) -> int:
    labels = log.categories.get(column, default)
    return labels.index(label) if label in labels else default.index(label)


def thrust_effort(log: TickLog, mask: np.ndarray, max_force: np.ndarray) -> float | None:
    """sqrt of the mean over the ticks of ``mask`` of the mean over the thrusters of (f / max_force)^2."""
    squares = [np.square(log[f"f_{name}"][mask] / limit) for name, limit in zip(THRUSTER_NAMES, max_force)]
    finite = [values[np.isfinite(values)] for values in squares]
    terms = sum(values.size for values in finite)
    return math.sqrt(sum(float(np.sum(values)) for values in finite) / terms) if terms else None


def saturated_fraction(log: TickLog, mask: np.ndarray, max_force: np.ndarray) -> float | None:
    """The fraction of the ticks in ``mask`` in which any |f_<thruster>_cmd| exceeds its max_force."""
    max_force = np.asarray(max_force, dtype=float).reshape(-1)
    if max_force.size != len(THRUSTER_NAMES):
        raise ValueError(f"max_force has {max_force.size} entries: must have one per thruster "
                         f"({', '.join(THRUSTER_NAMES)})")
    if not np.any(mask):
        return None
    commanded = np.column_stack([log[f"f_{name}_cmd"][mask] for name in THRUSTER_NAMES])
    clamped = np.any(np.abs(commanded) > max_force + SATURATION_TOLERANCE, axis=1)
    return float(np.mean(clamped))


def depth_overshoot(t: np.ndarray, z: np.ndarray, z_ref: np.ndarray) -> float | None:
    """The largest excursion beyond z_ref on the far side from where the leg started (m), 0.0 if none.

    The side the leg started on is that of its first sample with a reference: above the reference if z
    was shallower by more than ``DEPTH_TOLERANCE`` (the far side is then deeper), below it if deeper by
    more. A leg that starts within the tolerance (a depth leg taking over from a dive that ended on
    reaching the depth) is arriving: its far side is the one it was moving towards, from the first two
    samples. A leg that starts within the tolerance at rest has no far side and every excursion counts.
    None when there is no sample.
    """
    good = np.isfinite(z) & np.isfinite(z_ref)
    z, z_ref = z[good], z_ref[good]
    if z.size == 0:
        return None
    error = z - z_ref
    if error[0] < -DEPTH_TOLERANCE:
        side = 1.0
    elif error[0] > DEPTH_TOLERANCE:
        side = -1.0
    else:
        side = float(np.sign(z[1] - z[0])) if z.size > 1 else 0.0
    beyond = np.abs(error) if side == 0.0 else side * error
    return _number(max(0.0, float(np.max(beyond))))


def _depth_figures(t: np.ndarray, z: np.ndarray, z_ref: np.ndarray, start: float) -> dict:
    error = z - z_ref
    good = np.isfinite(error)
    settled = good & (t >= start + SETTLING_TIME)
    t_good, error_good = t[good], error[good]
    within = np.abs(error_good) <= DEPTH_TOLERANCE
    return {
        "depth_rms": _rms(error[settled]),
        "depth_max_abs": _max_abs(error[settled]),
        "depth_overshoot": depth_overshoot(t, z, z_ref),
        "time_to_depth": _since(t_good, _first(within), start),
        "time_to_depth_settled": _since(t_good, _settles(within), start),
    }


def _pitch_figures(t: np.ndarray, theta: np.ndarray, theta_ref: np.ndarray, start: float) -> dict:
    error = wrap_angles(theta - theta_ref)
    window = error[np.isfinite(error) & (t >= start + SETTLING_TIME)]
    rms, worst = _rms(window), _max_abs(window)
    return {
        "pitch_rms": rms,
        "pitch_max_abs": worst,
        "pitch_rms_deg": None if rms is None else math.degrees(rms),
        "pitch_max_abs_deg": None if worst is None else math.degrees(worst),
    }


def _line_figures(t: np.ndarray, x: np.ndarray, y: np.ndarray, cross_track: np.ndarray, proximity: np.ndarray,
                  geometry: Mapping, start: float) -> dict:
    return _path_figures(t, cross_track, proximity, start)


def _path_figures(t: np.ndarray, cross_track: np.ndarray, proximity: np.ndarray, start: float) -> dict:
    good = np.isfinite(cross_track)
    t_good, distance = t[good], np.abs(cross_track[good])
    converged = _first(distance <= CONVERGENCE_DISTANCE)
    after = distance[converged:] if converged is not None else distance[:0]
    return {
        "time_to_converge": _since(t_good, converged, start),
        "cross_track_rms": _rms(after),
        "cross_track_max": _max_abs(after),
        "time_to_proximity": _since(t, _first(proximity), start),
        "proximity_fraction": float(np.mean(proximity)) if proximity.size else None,
    }


def _signed_distance(x, y, a, b):
    """Signed distance of (x, y) to the line through a and b, positive to its right (x north, y east)."""
    heading = math.atan2(b[1] - a[1], b[0] - a[0])
    return (y - a[1]) * math.cos(heading) - (x - a[0]) * math.sin(heading)


def straight_figures(t: np.ndarray, x: np.ndarray, y: np.ndarray, geometry: Mapping, start: float):
    """The figures of a waypoints or rows leg (docs/missions.md), tick by tick: (the leg's time_to_converge,
    cross_track_rms, cross_track_max; then per straight time to converge, RMS, max; per turn its time and
    overshoot; the largest overshoot).

    The tick's segment: it starts at 0 and moves on to k + 1 at the first tick past the bisector at point
    k + 1. Straights: the rows (row_segments) or every segment. A straight is measured from its first tick
    within CONVERGENCE_DISTANCE at or past its start point (along-track >= 0) to its last; a turn from the tick after the straight before to the
    straight after's first converged tick; its overshoot is the first swing beyond the next straight's
    line, on the side away from the turn's centre, until the end of that straight's ticks.
    """
    points = [tuple(map(float, point)) for point in geometry["points"]]
    segments = len(points) - 1
    straights = list(geometry.get("row_segments", range(segments)))
    keep = np.isfinite(x) & np.isfinite(y)
    t, x, y = t[keep], x[keep], y[keep]
    unit = []
    for a, b in zip(points[:-1], points[1:]):
        length = math.dist(a, b)
        unit.append(((b[0] - a[0]) / length, (b[1] - a[1]) / length))
    on = np.empty(t.size, dtype=int)
    k = 0
    for i in range(t.size):
        while k < segments - 1:
            corner = points[k + 1]
            normal = (unit[k][0] + unit[k + 1][0], unit[k][1] + unit[k + 1][1])
            if (x[i] - corner[0]) * normal[0] + (y[i] - corner[1]) * normal[1] >= 0.0:
                k += 1
            else:
                break
        on[i] = k
    last_segment = k if t.size else 0
    times, rms, peak, pooled = [], [], [], []
    first_converged = []
    for s in straights:
        mine = on == s
        distance = np.abs(_signed_distance(x[mine], y[mine], points[s], points[s + 1]))
        a, b = points[s], points[s + 1]
        along = (x[mine] - a[0]) * (b[0] - a[0]) + (y[mine] - a[1]) * (b[1] - a[1])  # times the length
        entry = _first((distance <= CONVERGENCE_DISTANCE) & (along >= 0.0))
        first_converged.append(None if entry is None else int(np.flatnonzero(mine)[entry]))
        window = distance[entry:] if entry is not None else distance[:0]
        pooled.append(window)
        times.append(_since(t[mine], entry, start))
        rms.append(_rms(window))
        peak.append(_max_abs(window))
    turn_times, overshoots = [], []
    for j in range(len(straights) - 1):
        before, after = straights[j], straights[j + 1]
        if last_segment <= before:
            turn_times.append(None)
            overshoots.append(None)
            continue
        began = int(np.argmax(on > before))
        joined = first_converged[j + 1]
        turn_times.append(None if joined is None else _number(t[joined] - t[began]))
        if last_segment < after:
            overshoots.append(None)
            continue
        turning = sum(math.atan2(unit[m][0] * unit[m + 1][1] - unit[m][1] * unit[m + 1][0],
                                 unit[m][0] * unit[m + 1][0] + unit[m][1] * unit[m + 1][1])
                      for m in range(before, after))
        window = (on > before) & (on <= after)
        outside = -math.copysign(1.0, turning) * _signed_distance(x[window], y[window], points[after],
                                                                 points[after + 1])
        if turning == 0.0:
            outside = 0.0 * outside
        overshoot = 0.0
        crossed = np.flatnonzero(outside > 0.0)
        if crossed.size:
            swing = outside[crossed[0]:]
            back = np.flatnonzero(swing <= 0.0)
            overshoot = float(np.max(swing[:back[0]] if back.size else swing))
        overshoots.append(overshoot)
    everything = np.concatenate(pooled) if pooled else np.zeros(0)
    converged_times = [time for time in times if time is not None]
    known = [value for value in overshoots if value is not None]
    leg = {"time_to_converge": min(converged_times) if converged_times else None,
           "cross_track_rms": _rms(everything), "cross_track_max": _max_abs(everything)}
    return leg, [times, rms, peak, turn_times, overshoots, max(known) if known else None]


def circle_laps(x: np.ndarray, y: np.ndarray, center: Sequence[float], direction: str) -> float | None:
    """Revolutions about ``center`` from the first to the last sample, positive in ``direction``.

    The bearing of the vehicle from the centre is taken on a north-up map (east right), where "ccw"
    is counter-clockwise, and unwrapped sample by sample. None with fewer than two samples.
    """
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size < 2:
        return None
    bearing = np.unwrap(np.arctan2(x - float(center[0]), y - float(center[1])))  # angle from east towards north
    turns = (bearing[-1] - bearing[0]) / (2.0 * np.pi)
    return _number(turns if direction != "cw" else -turns)


def _circle_figures(t: np.ndarray, x: np.ndarray, y: np.ndarray, cross_track: np.ndarray,
                    proximity: np.ndarray, geometry: Mapping, start: float) -> dict:
    reached = _first(proximity)
    if reached is None:
        return {"time_to_proximity": None, "radial_rms": None, "radial_max": None,
                "proximity_fraction": None, "laps": None}
    radial = cross_track[reached:]
    radial = radial[np.isfinite(radial)]
    center = geometry.get("center")
    laps = (circle_laps(x[reached:], y[reached:], center, geometry.get("direction", "ccw"))
            if center is not None else None)
    return {
        "time_to_proximity": _since(t, reached, start),
        "radial_rms": _rms(radial),
        "radial_max": _max_abs(radial),
        "proximity_fraction": float(np.mean(proximity[reached:])),
        "laps": laps,
    }


def _goto_figures(t: np.ndarray, x: np.ndarray, y: np.ndarray, cross_track: np.ndarray,
                  proximity: np.ndarray, geometry: Mapping, start: float) -> dict:
    target = geometry.get("target")
    if target is not None:
        distance = np.hypot(x - float(target[0]), y - float(target[1]))
    else:
        distance = np.abs(cross_track)
    reached = _first(proximity)
    figures = {"time_to_proximity": _since(t, reached, start),
               "hold_rms": None, "hold_p95": None, "hold_max": None}
    if reached is None:
        return figures
    hold = distance[(t >= t[reached] + HOLD_SETTLING_TIME) & np.isfinite(distance)]
    if hold.size:
        figures.update(hold_rms=_rms(hold), hold_p95=_number(np.percentile(hold, 95.0)),
                       hold_max=_max_abs(hold))
    return figures


#: The figures of each family of path-following modes (maresim.control.mode.FIGURES), by family.
_PATH_FIGURES = {"path": _line_figures, "circle": _circle_figures, "hold": _goto_figures}


def leg_metrics(log: TickLog, leg: LegInfo, max_force: np.ndarray) -> dict:
    """The accuracy figures of one leg (see the module docstring for their definitions)."""
    mask = leg_mask(log["leg"], leg)
    start = float(leg.start_time)
    figures: dict = {
        "name": leg.name,
        "index": int(leg.index),
        "vertical_mode": leg.vertical_mode,
        "horizontal_mode": leg.horizontal_mode,
        "start_time": _number(leg.start_time),
        "end_time": _number(leg.end_time),
        "duration": _number(leg.end_time - leg.start_time),
        "end_condition_met": bool(leg.end_condition_met),
        "ticks": int(np.count_nonzero(mask)),
        "saturated_fraction": saturated_fraction(log, mask, max_force),
        "thrust_effort": thrust_effort(log, mask, max_force),
    }
    t = log.t[mask]
    families = (*VERTICAL_BY_NAME[leg.vertical_mode].metrics, *HORIZONTAL_BY_NAME[leg.horizontal_mode].metrics)
    if "depth" in families:
        figures.update(_depth_figures(t, log["z"][mask], log["z_ref"][mask], start))
    if "pitch" in families:
        figures.update(_pitch_figures(t, log["theta"][mask], log["theta_ref"][mask], start))
    path_family = next((family for family in families if family in _PATH_FIGURES), None)
    if path_family is not None:
        proximity = log["guidance_phase"][mask] == _code(log, "guidance_phase", "proximity", GUIDANCE_PHASES)
        cross_track = log["cross_track"][mask]
        if _estimated(log, mask):  # the controllers' cross_track is on the estimate: judge on the truth
            cross_track = leg_path_error(log["x"][mask], log["y"][mask], leg, cross_track)
        figures.update(_PATH_FIGURES[path_family](t, log["x"][mask], log["y"][mask], cross_track, proximity,
                                                  leg.geometry, start))
    straight_family = next((family for family in families if family in ("segments", "rows")), None)
    if straight_family is not None:
        values = [None] * 6
        if "points" in leg.geometry:
            own, values = straight_figures(t, log["x"][mask], log["y"][mask], leg.geometry, start)
            figures.update(own)
        figures.update(zip(FIGURES[straight_family], values))
    if "survey" in families:
        figures.update(survey_figures(log["x"][mask], log["y"][mask], leg.geometry))
    if _estimated(log, mask):
        figures.update(navigation_figures(log, mask))
    return figures


#: The grid on which coverage samples the survey rectangle (m).
COVERAGE_STEP = 0.5


def coverage(x: np.ndarray, y: np.ndarray, geometry: Mapping, step: float = COVERAGE_STEP) -> float | None:
    """The fraction of the survey rectangle of ``geometry`` (corner ``origin``, unit vectors ``along`` and
    ``across``, sizes ``length`` and ``width``) within ``swath / 2`` of the track (x, y), sampled at the
    centres of a grid of about ``step`` metres (one line of samples for a rectangle of no width).

    Each track sample marks the grid centres within swath / 2 of it (the track thinned to samples about
    step / 4 apart, so a centre is judged to within step / 8)."""
    good = np.isfinite(x) & np.isfinite(y)
    if not np.any(good):
        return None
    length, width, radius = float(geometry["length"]), float(geometry["width"]), 0.5 * float(geometry["swath"])
    (x0, y0), (ax, ay), (cx, cy) = geometry["origin"], geometry["along"], geometry["across"]
    a, c = (x[good] - x0) * ax + (y[good] - y0) * ay, (x[good] - x0) * cx + (y[good] - y0) * cy
    spacing = np.hypot(np.diff(a), np.diff(c))
    stride = max(1, int(0.25 * step / np.median(spacing))) if spacing.size and np.median(spacing) > 0 else 1
    a, c = a[::stride], c[::stride]
    counts = (max(1, int(math.ceil(length / step))), max(1, int(math.ceil(width / step))))
    steps = (length / counts[0], width / counts[1])
    covered = np.zeros(counts, dtype=bool)
    reach = [int(math.ceil(radius / size)) + 1 if size > 0 else 0 for size in steps]
    offsets = np.stack(np.meshgrid(np.arange(-reach[0], reach[0] + 1), np.arange(-reach[1], reach[1] + 1),
                                   indexing="ij"), axis=-1).reshape(-1, 2)
    for chunk in range(0, a.size, 2048):
        pa, pc = a[chunk:chunk + 2048, None], c[chunk:chunk + 2048, None]
        i = np.floor(pa / steps[0]).astype(int) + offsets[None, :, 0]
        j = (np.floor(pc / steps[1]).astype(int) if steps[1] > 0 else np.zeros_like(pc, dtype=int)) + offsets[None, :, 1]
        inside = (i >= 0) & (i < counts[0]) & (j >= 0) & (j < counts[1])
        near = np.hypot((i + 0.5) * steps[0] - pa, (j + 0.5) * steps[1] - pc) <= radius
        hit = inside & near
        covered[i[hit], j[hit]] = True
    return float(np.mean(covered))


def survey_figures(x: np.ndarray, y: np.ndarray, geometry: Mapping) -> dict:
    """``coverage`` (of the true track), the ``swath`` it counts and the survey's generated ``points``."""
    if "swath" not in geometry:
        return {"coverage": None, "swath": None, "points": None}
    return {"coverage": coverage(x, y, geometry), "swath": float(geometry["swath"]),
            "points": [list(point) for point in geometry["points"]]}


def _estimated(log: TickLog, mask: np.ndarray) -> bool:
    """Whether the leg was flown on estimates (acoustic positioning configured)."""
    return bool(np.any(np.isfinite(log["x_est"][mask])))


def leg_path_error(x: np.ndarray, y: np.ndarray, leg: LegInfo, logged: np.ndarray) -> np.ndarray:
    """The path error of the true position: signed distance to the line, distance to the circle minus its
    radius, or distance to the target; the logged (controller's) error where the geometry is missing.

    With acoustic positioning the controllers' cross_track is measured on the estimate; accuracy is
    judged on the truth.
    """
    path_error = HORIZONTAL_BY_NAME[leg.horizontal_mode].path_error
    if path_error is None or not leg.geometry:
        return logged
    try:
        return path_error(x, y, leg.geometry)
    except KeyError:  # a geometry without the mode's keys
        return logged


def navigation_figures(log: TickLog, mask: np.ndarray) -> dict:
    """Estimator and positioning figures of a leg: the RMS of the true estimation error, and the fixes.

    ``fixes_accepted_fraction`` is over the fixes received (accepted, rejected, or resetting the filter
    after too many rejections: ``estimator_resets``); lost fixes are counted apart.
    ``outliers_rejected_fraction`` is over the wild fixes received, and ``good_fixes_rejected_fraction``
    over the others.
    """
    error = np.hypot(log["x_est"][mask] - log["x"][mask], log["y_est"][mask] - log["y"][mask])
    status = log.labels("fix_status")[mask]
    finite = error[np.isfinite(error)]
    figures: dict = {"estimation_error_rms": _rms(finite),
                     "estimation_error_max": float(np.max(finite)) if finite.size else None,
                     "estimation_error_within_own_95_fraction": _within_own_95(log, mask)}
    accepted, rejected, lost = status == "accepted", status == "rejected", status == "lost"
    reset = status == "reset"
    outlier = log["fix_outlier"][mask] == 1.0
    received = accepted | rejected | reset
    figures.update({
        "fixes_received": int(np.count_nonzero(received)),
        "fixes_lost": int(np.count_nonzero(lost)),
        "estimator_resets": int(np.count_nonzero(reset)),
        "fixes_accepted_fraction": _fraction(accepted, received),
        "outliers_received": int(np.count_nonzero(received & outlier)),
        "outliers_rejected_fraction": _fraction(rejected & outlier, received & outlier),
        "good_fixes_rejected_fraction": _fraction(rejected & ~outlier, received & ~outlier),
    })
    return figures


def _within_own_95(log: TickLog, mask: np.ndarray) -> float | None:
    """The fraction of the leg's ticks with a finite error and sigmas whose error is inside the ellipse
    (e_x / sigma_x)^2 + (e_y / sigma_y)^2 <= 5.991 (chi-square, 2 dof, 95 %), tick by tick (issue 22)."""
    inside, judged = 0, 0
    for ex, ey, sx, sy in zip(log["x_est"][mask] - log["x"][mask], log["y_est"][mask] - log["y"][mask],
                              log["sigma_x"][mask], log["sigma_y"][mask]):
        if not all(math.isfinite(value) for value in (ex, ey, sx, sy)):
            continue
        judged += 1
        ratios = [0.0 if e == 0.0 else (math.inf if s == 0.0 else e / s) for e, s in ((ex, sx), (ey, sy))]
        inside += ratios[0] ** 2 + ratios[1] ** 2 <= -2.0 * math.log(0.05)
    return inside / judged if judged else None


def _fraction(part: np.ndarray, whole: np.ndarray) -> float | None:
    count = np.count_nonzero(whole)
    return float(np.count_nonzero(part & whole)) / count if count else None


def to_json_ready(value):
    """``value`` with numpy scalars and arrays made plain, tuples made lists and NaN or inf made None."""
    if isinstance(value, Mapping):
        return {str(key): to_json_ready(item) for key, item in value.items()}
    if isinstance(value, np.ndarray):
        return to_json_ready(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_json_ready(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _number(value)
    return value


def mission_summary(log: TickLog, legs: Sequence[LegInfo], max_force: np.ndarray,
                    extra: dict | None = None) -> dict:
    """``{"legs": [leg_metrics of each leg], "geometry": [each leg's LegInfo.geometry], **extra}``, ready for
    ``json.dump``; ``geometry`` (``{}`` for a leg without one) is what a report drawn from a run folder
    alone needs to draw the plan (maresim.report.mcap_export).

    ``extra`` (run-level facts: mission name, seed, wall time...) is made JSON-ready the same way; it may
    not have a key ``legs``.
    """
    extra = {} if extra is None else dict(extra)
    for key in ("legs", "geometry"):
        if key in extra:
            raise ValueError(f"extra summary entries must not have the key {key!r}: it holds the legs' "
                             f"{'figures' if key == 'legs' else 'geometry'}")
    return {"legs": [to_json_ready(leg_metrics(log, leg, max_force)) for leg in legs],
            "geometry": [to_json_ready(dict(leg.geometry)) for leg in legs], **to_json_ready(extra)}
