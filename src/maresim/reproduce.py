"""``maresim reproduce``: the experiments of the paper's section IV (figs. 13-19), flown twice, in one report.

Every paper mission (``missions/paper/``) is flown once on the true state and once "with acoustic
positioning as in the paper": the same mission with ``[positioning] rate_hz = 0.5, sigma = 1.5``
(section IV: fixes at 0.5 Hz, 1-2 m of error). :func:`reproduce` writes into one folder the PNG
figures and ``report.html``, a self-contained page (:mod:`maresim.report.html_report`) that gives for
each experiment what the paper's figure shows, our figure with both variants, and a table of the
figures measured by :mod:`maresim.report.experiments` (always on the true state).

When the log carries the estimator's columns (x_est, y_est, sigma_x, sigma_y, fix_x, fix_y,
fix_status) the plan views draw the estimate and the fixes and the tables add the estimation error;
without them the positioning variant is reported as it flew, and the report says the estimator was
not in the loop.
"""

from __future__ import annotations

import dataclasses
import datetime
import io
import math
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .errors import SimulationError  # noqa: E402
from .mission.loading import LoadedMission, mission_from_dict  # noqa: E402
from .missions import PAPER_MISSIONS  # noqa: E402
from .output_folder import OutputFolder, using  # noqa: E402
from .flight.mission_run import MissionResult, fly  # noqa: E402
from .report import experiments as ex  # noqa: E402
from .report.html_report import Image, Section, Table, write_html  # noqa: E402
from .report.metrics import CONVERGENCE_DISTANCE, circle_laps  # noqa: E402
from .report.mission_figures import envelope  # noqa: E402
from .report.sea_state import SEA_STATE, depth_keeping, sea_state_figure, sea_state_label  # noqa: E402

#: The acoustic positioning of section IV, added to every mission of the positioning variant.
PAPER_POSITIONING = {"rate_hz": 0.5, "sigma": 1.5}
#: The two variants each experiment is flown in, in the order of the table columns.
VARIANTS = ("true_state", "positioning")
VARIANT_LABELS = {
    "true_state": "true state",
    "positioning": "acoustic positioning (0.5 Hz, \u03c3 = 1.5 m)",
}
#: Short names for panel titles.
VARIANT_SHORT = {"true_state": "true state", "positioning": "acoustic positioning"}
VARIANT_STYLES = {
    "true_state": {"color": "tab:blue", "linestyle": "-"},
    "positioning": {"color": "tab:orange", "linestyle": "--"},
}
#: The paper missions, by the key the report uses for them.
PAPER_FILES = {
    "vertical": "vertical.toml",
    "line": "line.toml",
    "line_u0.50": "line_speeds/line_u0.50.toml",
    "line_u0.75": "line_speeds/line_u0.75.toml",
    "line_u1.00": "line_speeds/line_u1.00.toml",
    "circle": "circle.toml",
    "station": "station.toml",
    "vertical_waves": "vertical.toml",
}
#: The missions flown in a sea state (their [waves]): experiment A again in the sea of report.sea_state.
IN_WAVES = {"vertical_waves": SEA_STATE}
LINE_SPEEDS = {"line_u0.50": 0.50, "line_u0.75": 0.75, "line_u1.00": 1.00}
#: Fig. 17: by this distance travelled (m) every speed has joined the line (about 60 m in).
ON_THE_LINE = 100.0
SPEED_COLORS = {"line_u0.50": "tab:blue", "line_u0.75": "tab:green", "line_u1.00": "tab:red"}
DEFAULT_OUT = Path("runs/reproduce")
REPORT_NAME = "report.html"
DPI = 100
#: Plan views draw at most this many samples of a path.
PLAN_POINTS = 4000
REFERENCE_STYLE = {"color": "black", "linestyle": ":", "linewidth": 1.2}
GEOMETRY_STYLE = {"color": "0.2", "linestyle": "--", "linewidth": 1.0}
ESTIMATE_STYLE = {"color": "tab:purple", "linewidth": 0.8, "alpha": 0.8}

Flights = Mapping[tuple[str, str], MissionResult]


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` wrote and measured.

    ``tables`` maps each experiment's section anchor to its table of measured figures; ``flights``
    holds every run by (mission key, variant); ``estimator_in_loop`` is whether the positioning runs
    logged an estimate; ``failures`` lists the runs the integrator stopped (their partial logs are
    reported).
    """

    out_dir: Path
    report: Path
    figures: list[Path]
    tables: dict[str, Table]
    flights: dict[tuple[str, str], MissionResult]
    estimator_in_loop: bool
    failures: list[str]
    seconds: float


# --- flying ----------------------------------------------------------------------------------------

def paper_mission(key: str, *, positioning: bool) -> LoadedMission:
    """The paper mission ``key`` of ``PAPER_FILES``, with the paper's acoustic positioning if asked."""
    path = PAPER_MISSIONS / PAPER_FILES[key]
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    if positioning:
        data["positioning"] = dict(PAPER_POSITIONING)
    if key in IN_WAVES:
        data["waves"] = dict(IN_WAVES[key])
    return mission_from_dict(data, source=str(path), base_dir=path.parent)


def fly_experiments(keys: Sequence[str] = tuple(PAPER_FILES)) -> tuple[dict[tuple[str, str], MissionResult], list[str]]:
    """Fly every mission of ``keys`` in both variants, once each; returns the runs and the failures.

    A run the integrator stops keeps its partial log (status ``failed``, the reason as ``message``);
    a run stopped with nothing flown raises its SimulationError.
    """
    flights: dict[tuple[str, str], MissionResult] = {}
    failures: list[str] = []
    for key in keys:
        for variant in VARIANTS:
            loaded = paper_mission(key, positioning=variant == "positioning")
            try:
                flights[key, variant] = fly(loaded)
            except SimulationError as exc:
                if exc.partial is None:
                    raise
                flights[key, variant] = dataclasses.replace(exc.partial, message=str(exc))
                failures.append(f"{PAPER_FILES[key]} ({VARIANT_LABELS[variant]}): {exc}")
    return flights, failures


# --- figures ---------------------------------------------------------------------------------------

def _thinned(count: int, limit: int = PLAN_POINTS) -> np.ndarray:
    """Indices of at most about ``limit`` evenly spread samples of ``count``, the last one included."""
    if count <= limit:
        return np.arange(count)
    return np.unique(np.append(np.arange(0, count, -(-count // limit)), count - 1))


def _new_figure(width: float, height: float, title: str) -> Figure:
    figure = Figure(figsize=(width, height), constrained_layout=True)
    figure.suptitle(title)
    return figure


def _plot_time(axis, t, values, **style) -> None:
    axis.plot(*envelope(t, values), **style)


def _finish(axis, xlabel: str | None, ylabel: str, title: str | None = None, legend: str | None = "best") -> None:
    if xlabel:
        axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    if title:
        axis.set_title(title, fontsize=10)
    axis.grid(True, alpha=0.3)
    if legend and axis.get_legend_handles_labels()[0]:
        axis.legend(loc=legend, fontsize=8)


def _plan_coordinates(x: np.ndarray, y: np.ndarray, north_right: bool) -> tuple[np.ndarray, np.ndarray]:
    """Plot coordinates of earth points: east right and north up, or north right and east down."""
    return (x, y) if north_right else (y, x)


def _setup_plan(axis, north_right: bool, title: str, adjustable: str = "datalim") -> None:
    if north_right:
        axis.set_xlabel("north x (m)")
        axis.set_ylabel("east y (m), axis points down")
        # North right and east down: the map turned, not mirrored. Set, not toggled: panels sharing their
        # y axis would otherwise each invert it and the inversions cancel.
        axis.yaxis.set_inverted(True)
    else:
        axis.set_xlabel("east y (m)")
        axis.set_ylabel("north x (m)")
    axis.set_aspect("equal", adjustable=adjustable)  # "box" where panels share their axes
    axis.grid(True, alpha=0.3)
    axis.set_title(title, fontsize=10)


def _draw_path(axis, flown: MissionResult, variant: str, *, north_right: bool = False,
               rows: np.ndarray | None = None, label: str | None = None) -> None:
    """The true path of a run (the ticks of ``rows``, or all) with its start marked."""
    log = flown.log
    chosen = np.arange(len(log)) if rows is None else np.flatnonzero(rows)
    if not chosen.size:
        return
    chosen = chosen[_thinned(chosen.size)]
    style = dict(VARIANT_STYLES[variant])
    axis.plot(*_plan_coordinates(log["x"][chosen], log["y"][chosen], north_right), linewidth=1.4,
              label=label or "true path", **style)
    axis.plot(*_plan_coordinates(log["x"][chosen[:1]], log["y"][chosen[:1]], north_right), "o",
              color=style["color"], markeredgecolor="black", markersize=6)


def _draw_positioning(axis, flown: MissionResult, *, north_right: bool = False, rows: np.ndarray | None = None,
                      frame: tuple[Sequence[float], float] | None = None) -> bool:
    """The estimate and the acoustic fixes of a run, when its log has them; whether anything was drawn.

    With ``frame`` = ((x, y), half width) the legend counts the fixes inside that square as well.
    """
    log = flown.log
    mask = np.ones(len(log), dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
    drawn = False
    if ex.has_estimate(log):
        chosen = np.flatnonzero(mask & np.isfinite(log["x_est"]) & np.isfinite(log["y_est"]))
        if chosen.size:
            chosen = chosen[_thinned(chosen.size)]
            axis.plot(*_plan_coordinates(log["x_est"][chosen], log["y_est"][chosen], north_right),
                      label="estimate", **ESTIMATE_STYLE)
            drawn = True
    for status, points in ex.fixes(log, mask).items():
        rejected = status in ("rejected", "outlier")
        count = f"{len(points)}"
        if frame is not None:
            (cx, cy), half = frame
            inside = np.count_nonzero((np.abs(points[:, 0] - cx) <= half) & (np.abs(points[:, 1] - cy) <= half))
            count = f"{inside} of {len(points)} in the frame"
        label = f"acoustic fixes ({count})" if status == "fix" else f"acoustic fixes, {status} ({count})"
        axis.plot(*_plan_coordinates(points[:, 0], points[:, 1], north_right), "x" if rejected else ".",
                  color="tab:red" if rejected else "0.15", markersize=5 if rejected else 3.5, linestyle="none",
                  label=label, zorder=3)
        drawn = True
    return drawn


def _line_geometry(flown: MissionResult) -> dict:
    return next(leg.geometry for leg in flown.legs if leg.horizontal_mode == "line")


def _circle_geometry(flown: MissionResult) -> dict:
    return next(leg.geometry for leg in flown.legs if leg.horizontal_mode == "circle")


def _goto_geometry(flown: MissionResult) -> dict:
    return next(leg.geometry for leg in flown.legs if leg.horizontal_mode == "goto")


def _both(flights: Flights, key: str) -> list[tuple[str, MissionResult]]:
    return [(variant, flights[key, variant]) for variant in VARIANTS]


def vertical_figure(flights: Flights) -> Figure:
    """Figs. 13-14: depth against z_ref and pitch against theta_ref over time, both variants."""
    figure = _new_figure(11, 7.2, "Experiment A (figs. 13-14): dive to 1.5 m, then pitch steps at that depth")
    depth, pitch = figure.subplots(2, 1, sharex=True)
    for variant, flown in _both(flights, "vertical"):
        log, style = flown.log, VARIANT_STYLES[variant]
        _plot_time(depth, log.t, log["z"], linewidth=1.4, label=VARIANT_LABELS[variant], **style)
        _plot_time(pitch, log.t, np.degrees(log["theta"]), linewidth=1.4, label=VARIANT_LABELS[variant], **style)
    log = flights["vertical", "true_state"].log
    _plot_time(depth, log.t, log["z_ref"], label="reference z_ref", **REFERENCE_STYLE)
    _plot_time(pitch, log.t, np.degrees(log["theta_ref"]), label="reference \u03b8_ref", **REFERENCE_STYLE)
    for leg in flights["vertical", "true_state"].legs[1:]:
        for axis in (depth, pitch):
            axis.axvline(leg.start_time, color="0.6", linewidth=0.7, zorder=0.5)
    depth.invert_yaxis()
    _finish(depth, None, "depth z (m), axis points down", "fig. 13: depth", legend="upper right")
    _finish(pitch, "t (s)", "pitch \u03b8 (deg)", "fig. 14: pitch (grey lines: the leg switches)",
            legend="lower left")
    return figure


def vertical_waves_figure(flights: Flights) -> Figure:
    """Experiment A in calm water and in the sea state (the true-state runs): measured depth and pitch."""
    return sea_state_figure(flights["vertical", "true_state"], flights["vertical_waves", "true_state"])


def line_plan_figure(flights: Flights) -> Figure:
    """Fig. 15: the line followed in plan view, north to the right, one panel per variant."""
    figure = _new_figure(11, 5.4, "Experiment B (fig. 15): following the line y = 50 m at u = 0.5 m/s")
    axes = figure.subplots(2, 1, sharex=True, sharey=True)
    for axis, (variant, flown) in zip(axes, _both(flights, "line")):
        geometry = _line_geometry(flown)
        (x1, y1), (x2, y2) = geometry["start"], geometry["end"]
        axis.plot(*_plan_coordinates(np.array([x1, x2]), np.array([y1, y2]), True), label="the line",
                  **GEOMETRY_STYLE)
        _draw_positioning(axis, flown, north_right=True)
        _draw_path(axis, flown, variant, north_right=True)
        _setup_plan(axis, True, f"{VARIANT_SHORT[variant]} (map turned: north to the right, east down)", "box")
        axis.legend(loc="lower right", fontsize=8)
    return figure


def line_speed_figure(flights: Flights) -> Figure:
    """Fig. 16: the forward velocity u against u_ref, the start and the whole run; with the estimator,
    also its speed over ground (the paper differentiates the position)."""
    figure = _new_figure(11, 4.2, "Experiment B (fig. 16): forward velocity u during the line following")
    axes = figure.subplots(1, 2, gridspec_kw={"width_ratios": [1, 2]})
    start_window = 30.0
    for axis in axes:
        for variant, flown in _both(flights, "line"):
            log = flown.log
            _plot_time(axis, log.t, log["u"], linewidth=1.3, label=f"u, {VARIANT_SHORT[variant]}",
                       **VARIANT_STYLES[variant])
            if ex.has_estimate(log):
                _plot_time(axis, log.t, np.hypot(log["vx_est"], log["vy_est"]), color="tab:purple",
                           linewidth=0.8, alpha=0.8, label=f"speed over ground, estimated ({VARIANT_SHORT[variant]})")
        log = flights["line", "true_state"].log
        _plot_time(axis, log.t, log["u_ref"], label="reference u_ref", **REFERENCE_STYLE)
    axes[0].set_xlim(0.0, start_window)
    _finish(axes[0], "t (s)", "u (m/s), relative to the water", f"the first {start_window:g} s", legend=None)
    _finish(axes[1], "t (s)", "", "the whole run", legend="lower right")
    return figure


def line_speeds_figure(flights: Flights) -> Figure:
    """Fig. 17: cross-track error against distance travelled at three speeds, and the curves' spread."""
    figure = _new_figure(12, 4.6, "Fig. 17: cross-track error against distance travelled, gains scaled by eq. (50)")
    axes = figure.subplots(1, 3)
    grid = ex.LINE_SPEEDS_GRID
    highest = 0.0
    for axis, variant in zip(axes[:2], VARIANTS):
        curves = []
        for key, speed in LINE_SPEEDS.items():
            curve = ex.cross_track_along_path(flights[key, variant], grid)
            curves.append(curve)
            axis.plot(grid, curve, color=SPEED_COLORS[key], linewidth=1.3, label=f"u = {speed:.2f} m/s")
        _finish(axis, "distance travelled (m)", "cross-track error e_d (m)", VARIANT_SHORT[variant],
                legend="lower right")
        spread = ex.largest_spread(curves)
        highest = max(highest, float(spread.max()))
        axes[2].plot(grid, spread, linewidth=1.3, label=VARIANT_SHORT[variant], **VARIANT_STYLES[variant])
    axes[2].set_ylim(0.0, 1.3 * highest if highest > 0 else 1.0)  # room for the legend above the curves
    _finish(axes[2], "distance travelled (m)", "largest minus smallest (m)", "spread between the three curves",
            legend="upper right")
    return figure


def circle_plan_figure(flights: Flights) -> Figure:
    """Fig. 18: the circle of radius 5 m about (25, 0) m in the current, plan view per variant."""
    figure = _new_figure(10, 5.6, "Experiment C (fig. 18): circle r = 5 m about (25, 0) m, current [0.2, 0.3] m/s")
    axes = figure.subplots(1, 2, sharex=True, sharey=True)
    for axis, (variant, flown) in zip(axes, _both(flights, "circle")):
        geometry = _circle_geometry(flown)
        (xc, yc), radius = geometry["center"], float(geometry["radius"])
        axis.add_patch(Circle((yc, xc), radius, fill=False, **GEOMETRY_STYLE, label="the circle"))
        axis.plot([yc], [xc], "+", color="0.2", markersize=10)
        _draw_positioning(axis, flown)
        _draw_path(axis, flown, variant)
        _setup_plan(axis, False, VARIANT_SHORT[variant], "box")
        axis.legend(loc="lower left", fontsize=7)
    return figure


def _hold_rows(flown: MissionResult) -> np.ndarray:
    reached = ex.time_to_proximity(flown)
    return flown.log.t >= reached + ex.HOLD_AFTER


def station_plan_figure(flights: Flights) -> Figure:
    """Fig. 19: the path to the target, and the hold (from HOLD_AFTER after proximity) zoomed per variant."""
    figure = _new_figure(12, 4.9, "Experiment D (fig. 19): go to (50, 30) m and hold it against the current")
    overview, *zooms = figure.subplots(1, 3)
    target = _goto_geometry(flights["station", "true_state"])["target"]
    for variant, flown in _both(flights, "station"):
        _draw_path(overview, flown, variant, label=VARIANT_SHORT[variant])
    overview.plot([target[1]], [target[0]], "X", color="black", markersize=9, label="target")
    _setup_plan(overview, False, "the whole run, true paths")
    overview.legend(loc="lower right", fontsize=8)
    for axis, (variant, flown) in zip(zooms, _both(flights, "station")):
        rows = _hold_rows(flown)
        reach = ex.distance_to(flown.log, target)[rows]
        radius = max(float(reach.max()) * 1.2 if reach.size else 1.0, 0.05)
        _draw_positioning(axis, flown, rows=rows, frame=(target, radius))
        _draw_path(axis, flown, variant, rows=rows, label="true path")
        axis.plot([target[1]], [target[0]], "X", color="black", markersize=9, label="target", zorder=4)
        axis.set_xlim(target[1] - radius, target[1] + radius)
        axis.set_ylim(target[0] - radius, target[0] + radius)
        _setup_plan(axis, False, f"the hold, {VARIANT_SHORT[variant]}", "box")
        axis.legend(loc="upper left", fontsize=7)
    return figure


def station_time_figure(flights: Flights) -> Figure:
    """Fig. 19 over time: distance to the target, heading from facing into the current, and depth."""
    figure = _new_figure(11, 7.6, "Experiment D (fig. 19): the hold over time")
    distance, heading, depth = figure.subplots(3, 1, sharex=True)
    target = _goto_geometry(flights["station", "true_state"])["target"]
    for variant, flown in _both(flights, "station"):
        log, style = flown.log, VARIANT_STYLES[variant]
        label = VARIANT_LABELS[variant]
        _plot_time(distance, log.t, np.maximum(ex.distance_to(log, target), 1e-3), linewidth=1.3, label=label,
                   **style)
        error = np.degrees(np.angle(np.exp(1j * (log["psi"] - ex.into_current_heading(log)))))
        after = log.t >= ex.time_to_proximity(flown)
        _plot_time(heading, log.t, np.where(after, error, np.nan), linewidth=1.3, label=label, **style)
        _plot_time(depth, log.t, log["z"], linewidth=1.3, label=label, **style)
        reached = ex.time_to_proximity(flown)
        if math.isfinite(reached):
            distance.axvline(reached + ex.HOLD_AFTER, color=style["color"], linewidth=0.7, linestyle=":")
    distance.set_yscale("log")
    _finish(distance, None, "distance to target (m), log", "true distance to the target (dotted: the hold "
            "is measured from here; below 1 mm drawn at 1 mm)", legend="upper right")
    _finish(heading, None, "\u03c8 \u2212 into-current (deg)", "heading from facing into the current, "
            "after reaching proximity", legend="upper right")
    depth.invert_yaxis()
    _finish(depth, "t (s)", "depth z (m), axis points down",
            "depth (only the pitch is controlled, nose down: it dives)", legend="upper right")
    return figure


# --- tables ----------------------------------------------------------------------------------------

#: The rows of the line's summary figures (ex.SUMMARY_LINE_FIGURES), labelled with summary.json's names and
#: what docs/missions.md ("The summary's figures of a path") defines them as.
SUMMARY_LINE_LABELS = {
    "time_to_converge": f"time_to_converge: first tick within {CONVERGENCE_DISTANCE:g} m of the line (s)",
    "cross_track_rms": "cross_track_rms: from that tick to the end of the leg (m)",
    "cross_track_max": "cross_track_max: largest |cross-track|, same ticks (m)",
}


def _cell(value, digits: int = 3) -> str:
    """A figure as text: fixed ``digits`` after the point, an em dash when undefined."""
    if value is None:
        return "\u2014"
    if isinstance(value, str):
        return value
    value = float(value)
    if not math.isfinite(value):
        return "\u2014"
    return f"{value:.{digits}f}"


def _columns() -> list[str]:
    return ["figure", *(f"{VARIANT_LABELS[variant]}" for variant in VARIANTS)]


def _row(label: str, measure: Callable[[str], object], digits: int = 3) -> list[str]:
    return [label, *(_cell(measure(variant), digits) for variant in VARIANTS)]


def _status(flights: Flights, keys: Sequence[str]) -> Callable[[str], str]:
    return lambda variant: ", ".join(flights[key, variant].status for key in keys)


def _estimator_rows(flights: Flights, key: str) -> list[list[str]]:
    """Estimation error and fix counts of the runs of ``key``, when any of them logged an estimate."""
    runs = {variant: flights[key, variant] for variant in VARIANTS}
    if not any(ex.has_estimate(flown.log) for flown in runs.values()):
        return []
    rows = [_row("position estimate error RMS, truth against x_est, y_est (m)",
                 lambda variant: ex.estimate_error_rms(runs[variant].log))]

    def fix_counts(variant: str) -> str:
        groups = ex.fixes(runs[variant].log)
        if not groups:
            return "\u2014"
        return ", ".join(f"{label} {len(points)}" for label, points in groups.items())

    rows.append(["acoustic fixes received, by status", *(fix_counts(variant) for variant in VARIANTS)])
    return rows


def _table(caption: str, rows: list[list[str]]) -> Table:
    note = ("Columns: " + "; ".join(f"\u201c{VARIANT_LABELS[variant]}\u201d is the run "
                                     + ("on the true state (no [positioning])" if variant == "true_state"
                                        else "with [positioning] rate_hz = 0.5, sigma = 1.5 added")
                                     for variant in VARIANTS)
            + ". Every figure is measured on the true state. \u2014: undefined (never reached) or not logged.")
    return Table(caption=caption, columns=_columns(), rows=rows, note=note)


def vertical_table(flights: Flights) -> Table:
    """Experiment A's measured figures (vertical_figures of both variants)."""
    figures = {variant: ex.vertical_figures(flights["vertical", variant]) for variant in VARIANTS}
    runs = {variant: flights["vertical", variant] for variant in VARIANTS}
    depth = figures["true_state"]["depth"]
    rows = [
        _row("run", _status(flights, ["vertical"])),
        _row(f"time to reach {depth:g} m in the dive at w = 0.5 m/s (s)", lambda v: figures[v]["dive_time"], 2),
        _row(f"overshoot below {depth:g} m after the dive (m)", lambda v: figures[v]["overshoot"], 3),
        _row(f"within {ex.DEPTH_BAND * 100:g} cm of the depth for good, after the dive (s)",
             lambda v: figures[v]["settle_5cm"], 2),
        _row(f"depth error RMS from {ex.DEPTH_STEADY_AFTER:g} s after the dive (m)",
             lambda v: figures[v]["depth_rms"], 4),
        _row("largest depth error, same window (m)", lambda v: figures[v]["depth_max"], 4),
    ]
    for step, (before, after) in enumerate(figures["true_state"]["pitch_steps_deg"]):
        rows.append(_row(f"pitch step {before:+.0f}\u00b0 \u2192 {after:+.0f}\u00b0: within "
                         f"{ex.PITCH_BAND_DEG:g}\u00b0 for good after (s)",
                         lambda v, step=step: figures[v]["pitch_settle"][step], 2))
    rows += [
        _row(f"largest pitch error from {ex.PITCH_FINAL_AFTER:g} s into any step (deg)",
             lambda v: max(figures[v]["pitch_final_error"], default=math.nan), 3),
        _row("thrust saturated after the dive (fraction of ticks)",
             lambda v: ex.saturated_fraction(runs[v], runs[v].log.t >= runs[v].legs[1].start_time), 3),
    ]
    calm = {variant: depth_keeping(flights["vertical", variant]) for variant in VARIANTS}
    waves = {variant: depth_keeping(flights["vertical_waves", variant]) for variant in VARIANTS}
    sea = sea_state_label()
    rows += [
        _row("calm water: measured depth error RMS after the dive (m)", lambda v: calm[v]["measured_depth_rms"], 4),
        _row(f"in waves ({sea}): measured depth error RMS (m)", lambda v: waves[v]["measured_depth_rms"], 4),
        _row("in waves: true depth error RMS (m)", lambda v: waves[v]["true_depth_rms"], 4),
        _row("calm water: pitch error RMS, steps settled (deg)", lambda v: calm[v]["pitch_rms_deg"], 3),
        _row("in waves: pitch error RMS, steps settled (deg)", lambda v: waves[v]["pitch_rms_deg"], 3),
    ]
    return _table("Experiment A: measured figures (figs. 13-14)", rows)


def line_table(flights: Flights) -> Table:
    """Experiment B's measured figures (the line leg's summary figures, the speed of fig. 16)."""
    runs = {variant: flights["line", variant] for variant in VARIANTS}
    summary = {variant: ex.summary_line_figures(runs[variant]) for variant in VARIANTS}

    def speed_reached(variant: str) -> float:
        log = runs[variant].log
        reached = np.flatnonzero(log["u"] >= 0.9 * log["u_ref"])
        return float(log.t[reached[0]]) if reached.size else math.nan

    def speed_error(variant: str) -> float:
        log = runs[variant].log
        window = (log.t >= speed_reached(variant)) & np.isfinite(log["u_ref"])
        return float(np.sqrt(np.mean((log["u"] - log["u_ref"])[window] ** 2))) if window.any() else math.nan

    rows = [
        _row("run", _status(flights, ["line"])),
        _row("first in the proximity phase at (s)", lambda v: ex.time_to_proximity(runs[v]), 1),
        *(_row(SUMMARY_LINE_LABELS[name], lambda v, name=name: summary[v][name], digits)
          for name, digits in zip(ex.SUMMARY_LINE_FIGURES, (1, 4, 4))),
        _row("fig. 16: u first reaches 90 % of u_ref at (s)", speed_reached, 1),
        _row("fig. 16: u RMS error against u_ref from then on (m/s)", speed_error, 4),
        _row("thrust saturated (fraction of ticks)", lambda v: ex.saturated_fraction(runs[v]), 3),
        *_estimator_rows(flights, "line"),
    ]
    return _table("Experiment B: measured figures (figs. 15-16)", rows)


def line_speeds_table(flights: Flights) -> Table:
    """Fig. 17's measured figures: the spread between the curves and each speed's convergence."""
    grid = ex.LINE_SPEEDS_GRID
    spreads = {variant: ex.largest_spread([ex.cross_track_along_path(flights[key, variant], grid)
                                           for key in LINE_SPEEDS]) for variant in VARIANTS}
    rows = [
        _row("runs (u = 0.50, 0.75, 1.00 m/s)", _status(flights, list(LINE_SPEEDS))),
        _row(f"largest spread between the three curves over {grid[-1]:g} m travelled (m)",
             lambda v: float(spreads[v].max()), 3),
        _row("where it is largest: distance travelled (m)", lambda v: float(grid[int(np.argmax(spreads[v]))]), 1),
        _row("mean spread over the grid (m)", lambda v: float(spreads[v].mean()), 3),
        _row(f"largest spread beyond {ON_THE_LINE:g} m travelled, on the line (m)",
             lambda v: float(spreads[v][grid >= ON_THE_LINE].max()), 3),
    ]
    for key, speed in LINE_SPEEDS.items():
        figures = {variant: ex.summary_line_figures(flights[key, variant]) for variant in VARIANTS}

        def travelled_at(variant: str, key=key, figures=figures) -> float:
            converged = figures[variant]["time_to_converge"]
            if not math.isfinite(converged):
                return math.nan
            log = flights[key, variant].log
            return float(ex.distance_travelled(log)[int(np.searchsorted(log.t, converged))])

        rows.append(_row(f"u = {speed:.2f} m/s: {SUMMARY_LINE_LABELS['time_to_converge']}",
                         lambda v, figures=figures: figures[v]["time_to_converge"], 1))
        rows.append(_row(f"u = {speed:.2f} m/s: distance travelled by then (m)", travelled_at, 1))
    rows.append(_row("largest thrust saturation of the three runs (fraction of ticks)",
                     lambda v: max(ex.saturated_fraction(flights[key, v]) for key in LINE_SPEEDS), 3))
    return _table("Fig. 17: measured figures", rows)


def circle_table(flights: Flights) -> Table:
    """Experiment C's measured figures (circle_figures, laps, saturation)."""
    runs = {variant: flights["circle", variant] for variant in VARIANTS}
    figures = {variant: ex.circle_figures(runs[variant]) for variant in VARIANTS}

    def laps(variant: str) -> float:
        flown = runs[variant]
        geometry = _circle_geometry(flown)
        reached = flown.log.t >= ex.time_to_proximity(flown)
        value = circle_laps(flown.log["x"][reached], flown.log["y"][reached], geometry["center"],
                            geometry.get("direction", "ccw"))
        return math.nan if value is None else value

    rows = [
        _row("run", _status(flights, ["circle"])),
        _row("first in the proximity phase at (s)", lambda v: ex.time_to_proximity(runs[v]), 1),
        _row("radial error RMS from then on (m)", lambda v: figures[v].radial_rms, 3),
        _row("largest radial error, same window (m)", lambda v: figures[v].radial_max, 3),
        _row("fraction of that window in the proximity phase", lambda v: figures[v].proximity_fraction, 3),
        _row("depth error RMS, same window (m)", lambda v: figures[v].depth_rms, 4),
        _row("laps flown in proximity", laps, 2),
        _row("thrust saturated (fraction of ticks)", lambda v: ex.saturated_fraction(runs[v]), 3),
        *_estimator_rows(flights, "circle"),
    ]
    return _table("Experiment C: measured figures (fig. 18), the paper's circle law", rows)


def station_table(flights: Flights) -> Table:
    """Experiment D's measured figures (station_figures, depth drift, saturation)."""
    runs = {variant: flights["station", variant] for variant in VARIANTS}
    figures = {variant: ex.station_figures(runs[variant]) for variant in VARIANTS}

    def depth_range(variant: str) -> float:
        z = runs[variant].log["z"][_hold_rows(runs[variant])]
        return float(z.max() - z.min()) if z.size else math.nan

    hold = f"from {ex.HOLD_AFTER:g} s after reaching proximity"
    rows = [
        _row("run", _status(flights, ["station"])),
        _row("first in the proximity phase at (s)", lambda v: figures[v].time_to_proximity, 1),
        _row(f"distance to the target RMS, {hold} (m)", lambda v: figures[v].hold_rms, 3),
        _row("95th percentile of that distance (m)", lambda v: figures[v].hold_p95, 3),
        _row("largest distance, same window (m)", lambda v: figures[v].hold_max, 3),
        _row("mean heading error from facing into the current (deg)", lambda v: figures[v].mean_heading_error, 2),
        _row("largest |heading error|, same window (deg)", lambda v: figures[v].max_heading_error, 2),
        _row("depth range over the hold (m)", depth_range, 3),
        _row("thrust saturated (fraction of ticks)", lambda v: ex.saturated_fraction(runs[v]), 3),
        *_estimator_rows(flights, "station"),
    ]
    return _table("Experiment D: measured figures (fig. 19)", rows)


# --- the report ------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Experiment:
    anchor: str
    title: str
    paragraphs: tuple[str, ...]
    figures: tuple[tuple[str, Callable[[Flights], Figure], str], ...]  # file name, builder, caption
    table: Callable[[Flights], Table]


_POSITIONING_WORDS = ("The orange dashed curves are the same mission flown with the paper's acoustic "
                      "positioning (fixes at 0.5 Hz, 1.5 m standard deviation per axis).")

EXPERIMENTS = (
    _Experiment(
        "experiment-A", "A. Vertical motion (figs. 13-14)",
        ("The paper's figs. 13 and 14 put its simulation beside a sea trial: MARES dives at a constant heave "
         "speed of 0.5 m/s with zero pitch until it is 1.5 m deep, then vertical position controller 2 (the "
         "PI law of eq. 34-38) holds that depth while the pitch reference steps through several angles. "
         "What to compare: how quickly and with how little overshoot the depth settles at 1.5 m, that the "
         "depth stays put while the pitch changes (the two are controlled independently by the two vertical "
         "thrusters), and how fast each pitch step is followed without steady error.",
         "Depth and pitch are measured directly in the paper's setting, so acoustic positioning cannot change "
         "this experiment: the two variants should lie on top of each other. Our pitch steps are 0, +10, -10, "
         "+10 and 0 degrees, 30 s each; the paper does not give its sequence.",
         "The time to reach the depth is the end of the dive leg; the depth figures are measured against "
         "z_ref after it; a pitch step counts as settled once the error stays within 0.5 degrees.",
         "The paper puts the extra noise of its sea trial's depth and pitch down to waves and wind near the surface, "
         "which its model leaves out. The second figure flies the experiment again in a sea state (JONSWAP, "
         "Hs = 0.5 m, Tp = 4 s, going north-east, spread cos^2s with s = 2; 64 components drawn from the seed): "
         "the depth gauge reads the pressure, so the controllers hold the pressure depth and the vehicle heaves "
         "with the waves' pressure field; the last rows of the table give the depth and pitch RMS of each."),
        (("fig13_14_depth_pitch.png", vertical_figure,
          "Depth (top, axis pointing down) and pitch (bottom) against time; dotted: the references. "
          "Blue: true state; orange dashed: acoustic positioning."),
         ("fig13_14_waves.png", vertical_waves_figure,
          "The same experiment (true state) in calm water (blue) and in waves (red; docs/missions.md, [waves]): "
          "the depth the pressure gauge reads, which the controllers hold, and the true depth (orange), which "
          "follows the waves' pressure; the pitch below. The legends give the RMS errors after the dive.")),
        vertical_table,
    ),
    _Experiment(
        "experiment-B", "B. Line following (figs. 15-16)",
        ("Fig. 15 of the paper is the path of MARES told to follow the line y = 50 m northwards at "
         "u = 0.5 m/s: an approach at right angles to the line (eq. 40-42), then the proximity law (eq. 44-45) "
         "that drives the cross-track distance to zero. The paper's trace is noisy in the approach because "
         "it is drawn from the acoustic fixes. Fig. 16 is the forward velocity, which the paper derives by "
         "differentiating the position; ours is the logged u relative to the water, equal to the speed over "
         "ground here since this mission has no current.",
         "What to compare: the shape of the approach and where the vehicle joins the line, how long it takes "
         "to settle on it, the size of the remaining cross-track error, and that u rises to its reference "
         "and stays there. " + _POSITIONING_WORDS),
        (("fig15_line_plan.png", line_plan_figure,
          "Plan view turned so that north points right (east down; the map is rotated, not mirrored). "
          "Dashed grey: the line. Top: true state; bottom: acoustic positioning, with the fixes as dots "
          "and the estimate when the log has them."),
         ("fig16_line_speed.png", line_speed_figure,
          "Forward velocity u against u_ref (dotted). Blue: true state; orange dashed: acoustic positioning.")),
        line_table,
    ),
    _Experiment(
        "fig-17", "Fig. 17: the line at three speeds",
        ("Fig. 17 of the paper flies the line of experiment B at several forward speeds with the line "
         "controller's gains scaled with the speed by eq. (50), and plots the distance to the line for each. "
         "The paper's point is that the errors nearly coincide, so the vehicle describes the same path in "
         "space whatever its speed. We fly u = 0.50, 0.75 and 1.00 m/s and, as that claim requires, draw the "
         "errors against the distance travelled rather than time (our log measures the error in the approach "
         "too, where the paper shows zero).",
         "What to compare: how close the three curves are, both in the approach and where they join the "
         "line; the third panel gives the spread between the largest and smallest curve at each distance."),
        (("fig17_line_speeds.png", line_speeds_figure,
          "Cross-track error against distance travelled at three speeds: true state (left), acoustic "
          "positioning (middle), and the spread between the curves for both (right)."),),
        line_speeds_table,
    ),
    _Experiment(
        "experiment-C", "C. Circle following (fig. 18)",
        ("Fig. 18 of the paper is the path of MARES following a circle of radius 5 m about (25, 0) m at 25 m "
         "depth in a current of [0.2, 0.3, 0] m/s: an approach towards the centre (eq. 52-54), then the "
         "proximity law of eq. (55-57) that keeps the vehicle on the circle. Eq. (57) has no turn-rate "
         "feed-forward and no compensation of the current, so the path is pushed off the circle downstream "
         "and wanders by metres; the report flies the paper's law as shipped (the improved law is an option "
         "of the mission).",
         "What to compare: the approach, the shape of the laps and how far they stray from the circle, and "
         "whether the lap pattern stays the same lap after lap. " + _POSITIONING_WORDS),
        (("fig18_circle_plan.png", circle_plan_figure,
          "Plan view, north up. Dashed grey: the circle. Left: true state; right: acoustic positioning, with "
          "the fixes as dots and the estimate when the log has them."),),
        circle_table,
    ),
    _Experiment(
        "experiment-D", "D. Immobilization (fig. 19)",
        ("Fig. 19 of the paper shows MARES going to a point and holding it against a current with the "
         "immobilization controller (eq. 58-64), with positioning noise simulated; in the vertical plane only "
         "the pitch angle is controlled, held nose down, so that with its forward speed through the water the "
         "vehicle dives (the paper: it \u201cdives if it has negative \u03b8 and positive relative velocity u\u201d; "
         "our mission holds -5 degrees, the paper gives no angle). In steady state the nose turns into "
         "the current and the position wanders by the positioning noise. Our mission goes from (0, 0) to "
         "(50, 30) m in the current [0.2, 0.3, 0] m/s.",
         "What to compare: the straight approach, how tightly the position is held once there (the paper's "
         "hold wanders with its noise), and that the heading faces into the current, atan2(0.3, 0.2) + "
         "\u03c0, about 236 degrees. " + _POSITIONING_WORDS),
        (("fig19_station_plan.png", station_plan_figure,
          "Plan views, north up: the whole run for both variants (left), then the hold from 60 s after "
          "reaching proximity, zoomed to each variant's own scale: true state (middle), acoustic positioning "
          "(right) with its fixes."),
         ("fig19_station_time.png", station_time_figure,
          "Over time: true distance to the target (log scale), heading from facing into the current after "
          "reaching proximity, and depth. Blue: true state; orange dashed: acoustic positioning.")),
        station_table,
    ),
)


def _version() -> str:
    try:
        return metadata.version("maresim")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _machine() -> str:
    from .machine import machine_description

    return machine_description()


def _intro(estimator_in_loop: bool, failures: Sequence[str]) -> list[str]:
    paragraphs = [
        "The experiments of section IV of \u201cControl of the MARES Autonomous Underwater Vehicle\u201d, flown by "
        "maresim from the paper missions (missions/paper/), each twice: on the true state, and with acoustic "
        "positioning as in the paper, where the horizontal position comes from fixes at 0.5 Hz with 1.5 m of "
        "error per axis while depth, pitch and yaw are read exactly. Every figure in the tables is measured on "
        "the true state of the simulated vehicle, never on what the controllers believe.",
    ]
    if estimator_in_loop:
        paragraphs.append("The positioning runs fly on the estimator: their plan views show the fixes as dots "
                          "and the estimated path, and their tables add the estimation error.")
    else:
        paragraphs.append("Note: in this build the positioning runs logged no estimate (no x_est, y_est, "
                          "fix_x, fix_y columns): the positioning sensor and the estimator are not yet in the "
                          "simulation loop, so the controllers read the true position and the positioning "
                          "columns repeat the true-state runs. The report will show the fixes and the "
                          "estimate once they are.")
    for failure in failures:
        paragraphs.append(f"A run was stopped by the integrator and is reported up to that point: {failure}")
    return paragraphs


def write_report(flights: Flights, out_dir: Path | OutputFolder, *, failures: Sequence[str] = (),
                 flown_seconds: float = math.nan) -> Reproduction:
    """Draw the figures of every experiment and write them and ``report.html`` into ``out_dir``.

    ``flights`` holds a run per (mission key of ``PAPER_FILES``, variant of ``VARIANTS``);
    ``failures`` and ``flown_seconds`` (the time the runs took) are reported in the header. The previous
    report.html is removed first and the new one written last, each file atomically, so that a report
    in the folder always has every figure beside it.
    """
    started = time.perf_counter()
    with using(out_dir) as folder:
        folder.remove([REPORT_NAME])
        estimator_in_loop = any(ex.has_estimate(flights[key, "positioning"].log) for key in PAPER_FILES)
        sections, figures, tables = [], [], {}
        for experiment in EXPERIMENTS:
            images = []
            for name, build, caption in experiment.figures:
                buffer = io.BytesIO()
                build(flights).savefig(buffer, dpi=DPI, format="png")
                figures.append(folder.write_bytes(name, buffer.getvalue()))
                images.append(Image(buffer.getvalue(), alt=f"{experiment.title}: {name}", caption=caption))
            table = experiment.table(flights)
            tables[experiment.anchor] = table
            sections.append(Section(experiment.anchor, experiment.title, experiment.paragraphs, images, [table]))
        now = datetime.datetime.now(datetime.timezone.utc)
        flown = f", flown in {flown_seconds:.1f} s" if math.isfinite(flown_seconds) else ""
        header = [
            ("maresim", _version()),
            ("date", now.strftime("%Y-%m-%d %H:%M UTC")),
            ("machine", _machine()),
            ("runs", f"{len(flights)} ({len(PAPER_FILES)} missions \u00d7 {len(VARIANTS)} variants){flown}"),
            ("variants", "; ".join(VARIANT_LABELS[variant] for variant in VARIANTS)),
            ("estimator in the loop", "yes" if estimator_in_loop else "no (the positioning runs logged no estimate)"),
        ]
        report = write_html(folder.file(REPORT_NAME), "MARES control: the experiments of section IV reproduced",
                            header, _intro(estimator_in_loop, failures), sections)
    seconds = time.perf_counter() - started + (flown_seconds if math.isfinite(flown_seconds) else 0.0)
    return Reproduction(folder.path, report, figures, tables, dict(flights), estimator_in_loop, list(failures),
                        seconds)


def reproduce(out_dir: Path | OutputFolder = DEFAULT_OUT) -> Reproduction:
    """Fly the paper's experiments in both variants and write the PNGs and ``report.html`` into ``out_dir``
    (checked and locked before anything flies)."""
    with using(out_dir) as folder:
        started = time.perf_counter()
        flights, failures = fly_experiments()
        return write_report(flights, folder, failures=failures, flown_seconds=time.perf_counter() - started)


__all__ = [
    "DEFAULT_OUT", "EXPERIMENTS", "PAPER_FILES", "PAPER_POSITIONING", "REPORT_NAME", "Reproduction", "VARIANTS",
    "VARIANT_LABELS", "circle_plan_figure", "circle_table", "fly_experiments", "line_plan_figure",
    "line_speed_figure", "line_speeds_figure", "line_speeds_table", "line_table", "paper_mission", "reproduce",
    "station_plan_figure", "station_table", "station_time_figure", "vertical_figure", "vertical_table",
    "vertical_waves_figure",
    "write_report",
]
