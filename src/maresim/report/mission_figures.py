"""The figures of a flown mission, from its tick log and leg descriptions: the plots a person looks at first.

``write_mission_figures`` writes these PNGs into a folder (``figure_names``; docs/mission_figures.md defines
them):

- ``plan.png``: the path in plan view (east to the right, north up, equal scale), coloured by leg, with
  every leg's plan geometry as its horizontal mode declares it (``Mode.plan``,
  maresim.control.plan_geometry: the same the Foxglove export's /mission/plan draws): its polylines and
  circles dashed (a boundary such as a goto's tolerance dotted), their direction arrows in the leg's colour,
  its marked points and labels; start and end marked, and the current;
- ``depth_pitch.png``: depth against z_ref (the depth axis points down) and pitch against theta_ref (deg);
- ``speeds.png``: u, w against u_ref, w_ref (m/s) and q, r against q_ref, r_ref (deg/s);
- ``thrusts.png``: the applied thrust of each thruster, the commanded one dotted, its limits dashed;
- ``lyapunov.png``: V_vertical and V_horizontal, a log panel each: the upper envelope over the range;
- ``path_error.png``: each leg's true path error (figure_log's ``path_error``), signed, and its size on a
  log axis with the mission's requirements;
- ``estimate.png``, for a run flown on acoustic positioning only: the estimate's true error north and
  east in the filter's 2 sigma band.

The time plots mark the start of every leg with a vertical line labelled with the leg's name (names that
would overlap moved apart once the axes are placed). The
``*_figure`` functions build one figure each (a ``matplotlib.figure.Figure`` outside pyplot, so nothing
global is left open) for callers who want to show or restyle it.

Every function takes as ``log`` a whole TickLog, or the bounded summary of one fed in chunks
(``maresim.report.figure_log.FigureLog``, or the ``FigureSummary`` it gives, which is what to send to
another process): the figures look the same from either.
"""

from __future__ import annotations

import gc
import io
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402
from matplotlib.transforms import blended_transform_factory, offset_copy  # noqa: E402

from ..model.vehicle import THRUSTER_NAMES  # noqa: E402
from ..output_folder import OutputFolder, using  # noqa: E402
from ..sim.log import TickLog  # noqa: E402
from .figure_log import BINS, FigureLog, FigureSummary  # noqa: E402
from .figure_base import (  # noqa: E402,F401  (Drawable, DPI, PNG_COMPRESSION, GEOMETRY_COLOR re-exported)
    DPI, GEOMETRY_COLOR, GEOMETRY_FIGURE, PNG_COMPRESSION, Drawable, figure_views as _views, titled_figure as _figure,
)
from ..control.plan_geometry import PlanGeometry  # noqa: E402
from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME  # noqa: E402
from ..guidance.registry import leg_plan  # noqa: E402
from ..sim.legs import LegInfo, leg_mask  # noqa: E402

#: Values of V at or below this are drawn at it, so that V = 0 keeps its place on the log axis.
LYAPUNOV_FLOOR = 1e-12
#: Time series longer than twice this are drawn through ``envelope`` (a 100 Hz log of an hour has 360,000
#: ticks, far more than a figure has pixels); the figure log's BINS: one number for how finely the time plots
#: are drawn, whole log or summary.
ENVELOPE_BINS = BINS
#: The margins of the figures (inches): left of the y axis' tick labels and label, below the x tick labels
#: and label; above the axes for the figure's title and the top axes' title; between two axes (sharing x,
#: so no tick labels between them), with more where the lower one has a title; right of the widest
#: legend. Fixed margins and measured labels instead of constrained layout, which found them in a
#: layout pass over every artist that cost as much as drawing the figure.
MARGINS = {"left": 0.12, "bottom": 0.5, "top": 0.62, "gap": 0.14, "title": 0.2, "right": 0.1}
#: How the plan view marks each kind of point of a plan (maresim.control.plan_geometry.POINT_KINDS), in the
#: order drawn: marker, size (points), colour and edge colour (LEG_COLOR: the leg's).
LEG_COLOR = "leg"
POINT_STYLES = {"waypoint": ("o", 3, LEG_COLOR, LEG_COLOR), "center": ("+", 10, GEOMETRY_COLOR, GEOMETRY_COLOR),
                "target": ("X", 10, LEG_COLOR, GEOMETRY_COLOR), "start": ("o", 5, GEOMETRY_COLOR, GEOMETRY_COLOR)}
#: Leg names on the time plots: their top (axes fraction), the gap between two stacked (pixels), their gid.
LEG_NAME_TOP, LEG_NAME_GAP, LEG_NAME_GID = 0.98, 3.0, "leg name"


def envelope(t: np.ndarray, values: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` thinned for drawing: of every one of ``bins`` equal runs of samples, its minimum and
    maximum, in time order, so that peaks (a saturated command, a spike of V) survive. A run with no finite
    value keeps one NaN sample, so gaps stay gaps. Series of up to ``2 * bins`` samples are returned as
    they are."""
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    n = values.size
    if n <= 2 * bins:
        return t, values
    run = -(-n // bins)
    padded = np.full(run * bins, np.nan)
    padded[:n] = values
    blocks = padded.reshape(bins, run)
    missing = np.isnan(blocks)
    empty = missing.all(axis=1)
    lowest = np.where(missing, np.inf, blocks).argmin(axis=1)
    highest = np.where(missing, -np.inf, blocks).argmax(axis=1)
    base = run * np.arange(bins)
    keep = np.concatenate([base[~empty] + lowest[~empty], base[~empty] + highest[~empty], base[empty]])
    keep = np.unique(keep[keep < n])
    return t[keep], values[keep]


def _plot_series(axis, t: np.ndarray, values: np.ndarray, **style):
    return axis.plot(*envelope(t, values), **style)[0]


def leg_color(index: int):
    """The colour of leg ``index`` in every figure."""
    return matplotlib.colormaps["tab10"](int(index) % 10)


def _legend_label(leg: LegInfo) -> str:
    return f"{leg.index}: {leg.name} ({leg.horizontal_mode}/{leg.vertical_mode})"


def _mark_legs(axis, legs: Sequence[LegInfo], *, names: bool) -> None:
    """A vertical line at the start of every leg, with the leg's name written along it, just after it, if
    ``names`` (``_place`` then moves names that would overlap apart: see ``_spread_leg_names``)."""
    on_top = blended_transform_factory(axis.transData, axis.transAxes)
    for leg in legs:
        axis.axvline(leg.start_time, color="0.45", linewidth=0.8, linestyle="-", zorder=0.5)
        if names and np.isfinite(leg.start_time):
            axis.text(leg.start_time, LEG_NAME_TOP, f"{leg.name} ", transform=on_top, rotation=90, va="top",
                      ha="left", fontsize=8, color="0.25", clip_on=True, gid=f"{LEG_NAME_GID} {leg.index}",
                      bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 1.0})


def _spread_leg_names(axis) -> None:
    """Move the leg names of ``axis`` (in time order) down their lines until none overlaps another: a name
    whose box meets one placed before goes below it. A name that no longer fits in the axes is shortened
    to the leg's number, then left out. Measured in the figure's pixels once the axes are placed."""
    texts = [text for text in axis.texts if str(text.get_gid()).startswith(LEG_NAME_GID)]
    if not texts:
        return
    renderer = axis.figure.canvas.get_renderer()
    bottom = axis.get_window_extent(renderer).y0
    to_axes = axis.transAxes.inverted()
    placed = []
    for text in texts:
        for attempt in (text.get_text(), text.get_gid().rsplit(" ", 1)[1] + " "):  # the name, then the number
            text.set_text(attempt)
            text.set_y(LEG_NAME_TOP)
            box = text.get_window_extent(renderer)
            while box.y0 >= bottom:
                hit = [other for other in placed if other.x0 < box.x1 + 1 and box.x0 < other.x1 + 1
                       and other.y0 < box.y1 + 1 and box.y0 < other.y1 + 1]
                if not hit:
                    break
                top = min(other.y0 for other in hit) - LEG_NAME_GAP
                text.set_y(to_axes.transform((0.0, top))[1])
                box = text.get_window_extent(renderer)
            if box.y0 >= bottom:
                break
        else:
            text.set_visible(False)
            continue
        placed.append(box)


def _finish_time_axis(axis, ylabel: str, title: str | None = None) -> None:
    axis.set_ylabel(ylabel)
    if title:
        axis.set_title(title, fontsize=10)
    axis.grid(True, alpha=0.3)
    if axis.get_legend_handles_labels()[0]:
        axis.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, borderaxespad=0.0)


def _place(figure: Figure, axes) -> None:
    """Lay ``axes`` (top to bottom) out within MARGINS, leaving room left of them for the widest y axis
    (tick labels and label) and right of them for the widest legend."""
    renderer = figure.canvas.get_renderer()
    legends = [legend.get_window_extent(renderer).width for axis in axes if (legend := axis.get_legend())]
    labels = [axis.yaxis.get_tightbbox(renderer) for axis in axes]
    width, height = figure.get_size_inches()
    left = max([box.width for box in labels if box is not None], default=0.0) / figure.dpi + MARGINS["left"]
    right = max(legends, default=0.0) / figure.dpi + 0.06 + MARGINS["right"]
    span = max(width - left - right, 0.3 * width)  # a legend wider than the figure: it is cut, the axes stay
    gaps = [MARGINS["gap"] + (MARGINS["title"] if axis.get_title() else 0.0) for axis in axes[1:]]
    each = (height - MARGINS["top"] - MARGINS["bottom"] - sum(gaps)) / len(axes)
    top = height - MARGINS["top"]
    for axis, gap in zip(axes, [*gaps, 0.0]):
        axis.set_position([left / width, (top - each) / height, span / width, each / height])
        top -= each + gap
    for axis in axes:
        _spread_leg_names(axis)


def _new_figure(rows: int, height: float, title: str):
    figure = _figure(12, height, title)
    axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    axes[-1].set_xlabel("t (s)")
    return figure, axes


# --- plan view -----------------------------------------------------------------------------------------

def _draw_current(axis, current: tuple[float, float, float]) -> Line2D | None:
    """An arrow of fixed length in the upper left of the plot along the current; its legend handle."""
    north, east = float(current[0]), float(current[1])
    speed = float(np.hypot(north, east))
    if not np.isfinite(speed) or speed <= 0.0:
        return None
    half = 18.0  # points
    dx, dy = half * east / speed, half * north / speed
    figure = axis.figure
    centre = (0.09, 0.88)
    axis.annotate("", xy=centre, xycoords=offset_copy(axis.transAxes, figure, x=dx, y=dy, units="points"),
                  xytext=centre, textcoords=offset_copy(axis.transAxes, figure, x=-dx, y=-dy, units="points"),
                  arrowprops={"arrowstyle": "-|>", "color": "tab:cyan", "linewidth": 2.5, "mutation_scale": 20})
    axis.annotate("current", xy=centre, xycoords="axes fraction", xytext=(0.0, -half - 4.0),
                  textcoords="offset points", ha="center", va="top", fontsize=8, color="tab:cyan")
    toward = float(np.degrees(np.arctan2(east, north))) % 360.0
    return Line2D([], [], color="tab:cyan", marker=r"$\rightarrow$", markersize=14, linestyle="none",
                  label=f"current {speed:.2f} m/s, toward {toward:.0f} deg")


def _draw_fixes(axis, views: FigureSummary) -> None:
    """Acoustic fixes (accepted: grey dots; rejected: red crosses, when on the map) and the estimate."""
    if not views.fix_counts:
        return
    log, plan = views.fixes, views.plan
    status = log.labels("fix_status")
    fixes = np.isfinite(log["fix_x"])
    accepted = fixes & (status == "accepted")
    axis.plot(plan["y_est"], plan["x_est"], color="black", linewidth=0.6, linestyle=":", label="estimate", zorder=2)
    axis.scatter(log["fix_y"][accepted], log["fix_x"][accepted], s=6, color="0.45", label="fixes accepted", zorder=2)
    rejected = fixes & (status == "rejected")
    if views.fix_counts.get("rejected", 0):
        keep = rejected & (np.hypot(log["fix_x"] - log["x"], log["fix_y"] - log["y"]) < 30.0)
        axis.scatter(log["fix_y"][keep], log["fix_x"][keep], s=18, marker="x", color="tab:red",
                     label=f"fixes rejected ({views.fix_counts['rejected']}; shown within 30 m)", zorder=2)


def _draw_plan(axis, plan: PlanGeometry, color) -> None:
    """A leg's plan geometry (east right): polylines and direction circles dashed, boundaries dotted, in
    GEOMETRY_COLOR; direction arrows filled with the leg's ``color``; points by POINT_STYLES; labels."""
    from matplotlib.patches import Circle, FancyArrowPatch

    def arrow(tail, head, **style) -> None:
        axis.add_patch(FancyArrowPatch((tail[1], tail[0]), (head[1], head[0]), arrowstyle="-|>", mutation_scale=20,
                                       facecolor=color, edgecolor=GEOMETRY_COLOR, linewidth=1.0, zorder=4, **style))

    for line in plan.polylines:
        north, east = np.asarray(line.points, dtype=float).T
        axis.plot(east, north, linestyle="--", color=GEOMETRY_COLOR, linewidth=1.0, zorder=2.5)
        if line.arrow:
            arrow(*line.arrow_ends())
    for circle in plan.circles:
        path = circle.direction is not None
        axis.add_patch(Circle(circle.center[::-1], circle.radius, fill=False, linestyle="--" if path else ":",
                              edgecolor=GEOMETRY_COLOR, linewidth=1.0 if path else 1.2, zorder=2.5))
        if path:  # the arrow bends with the circle
            arrow(*circle.arrow_ends(), connectionstyle=f"arc3,rad={-0.1 * circle.sense}")
    for kind, (marker, size, face, edge) in POINT_STYLES.items():
        points = np.array([point.at for point in plan.points if point.kind == kind], dtype=float).reshape(-1, 2)
        if points.size:
            axis.plot(points[:, 1], points[:, 0], linestyle="none", marker=marker, markersize=size,
                      color=color if face == LEG_COLOR else face, markeredgecolor=color if edge == LEG_COLOR else edge,
                      zorder=4)
    for label in plan.labels:
        axis.annotate(label.text, xy=label.at[::-1], xytext=(4.0, 4.0), textcoords="offset points", fontsize=7,
                      color=GEOMETRY_COLOR, zorder=4)


def plan_figure(log: Drawable, legs: Sequence[LegInfo], *, current: tuple[float, float, float],
                title: str) -> Figure:
    """The plan view: path by leg, every leg's geometry, start, end and current."""
    figure = _figure(11, 8.5, title)
    axis = figure.subplots()
    views = _views(log)
    log = views.plan
    x, y = log["x"], log["y"]
    if len(log):
        axis.plot(y, x, color="0.75", linewidth=1.0, zorder=1)  # ticks outside any leg stay visible
    leg_column = log["leg"]
    for leg in legs:
        color = leg_color(leg.index)
        rows = np.flatnonzero(leg_mask(leg_column, leg))
        if rows.size and rows[-1] + 1 < len(log):
            rows = np.append(rows, rows[-1] + 1)  # join the next leg's first point: no gap in the path
        axis.plot(y[rows], x[rows], color=color, linewidth=1.8, label=_legend_label(leg), zorder=2)
        plan = leg_plan(leg.horizontal_mode, leg.geometry)
        if plan is not None:
            _draw_plan(axis, plan, color)
    _draw_fixes(axis, views)
    if len(log):
        axis.plot(y[0], x[0], "o", color="tab:green", markeredgecolor="black", markersize=9, label="start",
                  zorder=3)
        axis.plot(y[-1], x[-1], "s", color="tab:red", markeredgecolor="black", markersize=9, label="end",
                  zorder=3)
    handles, labels = axis.get_legend_handles_labels()
    current_handle = _draw_current(axis, current)
    if current_handle is not None:
        handles.append(current_handle)
        labels.append(current_handle.get_label())
    handles.append(Line2D([], [], color=GEOMETRY_COLOR, linestyle="--", linewidth=1.0))
    labels.append("planned geometry")
    axis.set_xlabel("east y (m)")
    axis.set_ylabel("north x (m)")
    axis.set_title("plan view (north up)", fontsize=10)
    axis.set_aspect("equal", adjustable="datalim")
    axis.grid(True, alpha=0.3)
    axis.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    _place(figure, [axis])
    return figure


# --- time plots -----------------------------------------------------------------------------------------

def _measured_and_reference(axis, t, measured, reference, name: str, reference_name: str) -> None:
    _plot_series(axis, t, measured, color="tab:blue", linewidth=1.3, label=name)
    _plot_series(axis, t, reference, color="black", linestyle="--", linewidth=1.0, label=reference_name)


def depth_pitch_figure(log: Drawable, legs: Sequence[LegInfo], *, title: str) -> Figure:
    """Depth against z_ref (axis pointing down) and pitch against theta_ref in degrees."""
    log = _views(log).series
    figure, (depth, pitch) = _new_figure(2, 7.5, title)
    t = log.t
    _measured_and_reference(depth, t, log["z"], log["z_ref"], "depth z", "z_ref")
    depth.invert_yaxis()
    _mark_legs(depth, legs, names=True)
    _finish_time_axis(depth, "depth z (m), axis points down", "depth")
    _measured_and_reference(pitch, t, np.degrees(log["theta"]), np.degrees(log["theta_ref"]), "pitch theta",
                            "theta_ref")
    _mark_legs(pitch, legs, names=False)
    _finish_time_axis(pitch, "pitch (deg)", "pitch")
    _place(figure, figure.axes)
    return figure


def speeds_figure(log: Drawable, legs: Sequence[LegInfo], *, title: str) -> Figure:
    """u, w (m/s) and q, r (deg/s) relative to the water, each against its reference."""
    log = _views(log).series
    figure, axes = _new_figure(4, 10.5, title)
    t = log.t
    panels = (("u", "surge u (m/s)", 1.0), ("w", "heave w (m/s)", 1.0),
              ("q", "pitch rate q (deg/s)", np.degrees(1.0)), ("r", "yaw rate r (deg/s)", np.degrees(1.0)))
    for number, (axis, (name, ylabel, scale)) in enumerate(zip(axes, panels)):
        _measured_and_reference(axis, t, scale * log[name], scale * log[f"{name}_ref"], name, f"{name}_ref")
        _mark_legs(axis, legs, names=number == 0)
        _finish_time_axis(axis, ylabel)
    axes[0].set_title("velocities relative to the water against their references (dashed)", fontsize=10)
    _place(figure, figure.axes)
    return figure


def thrusts_figure(log: Drawable, legs: Sequence[LegInfo], *, max_force: np.ndarray, title: str) -> Figure:
    """Applied thrust per thruster, the commanded thrust dotted, the limits +-max_force dashed."""
    log = _views(log).series
    max_force = np.asarray(max_force, dtype=float).reshape(-1)
    if max_force.size != len(THRUSTER_NAMES):
        raise ValueError(f"max_force has {max_force.size} entries: must have one per thruster "
                         f"({', '.join(THRUSTER_NAMES)})")
    figure, axes = _new_figure(len(THRUSTER_NAMES), 10.5, title)
    t = log.t
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:purple")
    for number, (axis, name, limit, color) in enumerate(zip(axes, THRUSTER_NAMES, max_force, colors)):
        applied, commanded = log[f"f_{name}"], log[f"f_{name}_cmd"]
        _plot_series(axis, t, applied, color=color, linewidth=1.3, label=f"{name} applied")
        _plot_series(axis, t, commanded, color=color, linestyle=":", linewidth=1.3, label=f"{name} commanded")
        for sign in (-1.0, 1.0):
            axis.axhline(sign * limit, color="black", linestyle="--", linewidth=0.8,
                         label=f"limit \u00b1{limit:g} N" if sign > 0 else None)
        values = np.abs(np.concatenate([applied, commanded]))
        values = values[np.isfinite(values)]
        largest = float(values.max()) if values.size else 0.0
        reach = min(max(1.15 * limit, 1.05 * largest), 3.0 * limit) if limit > 0 else max(1.05 * largest, 1.0)
        axis.set_ylim(-reach, reach)
        _mark_legs(axis, legs, names=number == 0)
        _finish_time_axis(axis, f"{name} (N)")
    axes[0].set_title("thrust: applied solid, commanded dotted (axis at most 3x the limit)", fontsize=10)
    _place(figure, figure.axes)
    return figure


def band(t: np.ndarray, values: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, low, high)``: of every run of ``ceil(n / bins)`` consecutive samples (one sample each for
    a short series; the two rows of a figure log's bucket for its summary), its first time and its
    smallest and largest finite value (NaN for a run without one)."""
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    n = values.size
    if n == 0:
        return t, values, values
    run = -(-n // bins)
    padded = np.full(run * (-(-n // run)), np.nan)
    padded[:n] = values
    blocks = padded.reshape(-1, run)
    missing = np.isnan(blocks)
    empty = missing.all(axis=1)
    low = np.where(empty, np.nan, np.where(missing, np.inf, blocks).min(axis=1))
    high = np.where(empty, np.nan, np.where(missing, -np.inf, blocks).max(axis=1))
    return t[::run], low, high


#: The Lyapunov plot spans at most this many decades below its highest value; lower values (and V = 0)
#: are drawn at its bottom.
LYAPUNOV_DECADES = 8.0
#: The Lyapunov plot's line is the largest V of each of this many runs of samples (V jumps with every
#: sensor sample: the envelope of a few hundred runs reads as a curve, that of thousands as noise).
LYAPUNOV_RUNS = 400


def _lyapunov_range(highs: np.ndarray) -> tuple[float, float]:
    """(bottom, top) of a Lyapunov panel: top 3x the largest value, bottom LYAPUNOV_DECADES below it (at
    least LYAPUNOV_FLOOR); from the largest value alone, which every summary of the log keeps."""
    finite = highs[np.isfinite(highs) & (highs > 0.0)]
    if not finite.size:
        return LYAPUNOV_FLOOR, 1.0
    top = 3.0 * float(finite.max())
    return max(top * 10.0 ** -LYAPUNOV_DECADES, LYAPUNOV_FLOOR), top


def lyapunov_figure(log: Drawable, legs: Sequence[LegInfo], *, title: str) -> Figure:
    """V_vertical and V_horizontal, one panel each on a log scale: the largest V of each of LYAPUNOV_RUNS
    stretches of ticks as a line (its upper envelope: V should fall after every leg's start) over the band from
    the smallest to the largest, shaded. Each panel spans LYAPUNOV_DECADES down from 3x its highest value;
    values below (V = 0 included) are drawn at the bottom; NaN is a gap."""
    log = _views(log, legs).series
    figure, axes = _new_figure(2, 7.5, title)
    t = log.t
    panels = zip(axes, ("V_vertical", "V_horizontal"), ("tab:blue", "tab:orange"))
    for number, (axis, name, color) in enumerate(panels):
        start, low, high = band(t, log[name], LYAPUNOV_RUNS)
        bottom, top = _lyapunov_range(high)
        # each stretch's values held from its start to the next one's, the last to the log's last tick
        start, low, high = (np.append(values, end) for values, end in ((start, t[-1:]), (low, low[-1:]),
                                                                       (high, high[-1:])))
        low, high = (np.clip(values, bottom, top) for values in (low, high))
        axis.fill_between(start, low, high, step="post", color=color, alpha=0.25, linewidth=0.0,
                          label=f"{name}: range of each stretch")
        axis.plot(start, high, drawstyle="steps-post", color=color, linewidth=1.2,
                  label=f"{name}: largest of each stretch")
        axis.set_yscale("log")
        axis.yaxis.set_minor_locator(NullLocator())  # a tick a decade is enough; minor ones cost a third of the figure
        axis.set_ylim(bottom, top)
        _mark_legs(axis, legs, names=number == 0)
        _finish_time_axis(axis, f"{name} (log)")
    span = -(-len(t) // LYAPUNOV_RUNS) * float(t[-1] - t[0]) / (len(t) - 1) if len(t) > 1 else 0.0  # of a run
    axes[0].set_title(r"Lyapunov functions $V = \frac{1}{2}\,e^{T} e$ of the velocity controllers: the largest "
                      f"of every {span:.3g} s, shaded down to the smallest", fontsize=10)
    _place(figure, figure.axes)
    return figure


#: The requirements of docs/missions.md that bound a leg's path error, by the family of its mode
#: (maresim.control.mode.FIGURES): a line at each one the mission sets, over the legs of that family.
REQUIREMENT_LINES = {"path": ("cross_track_max", "cross_track_rms"), "circle": ("radial_max", "radial_rms"),
                     "hold": ("hold_max", "hold_p95", "hold_rms")}
#: The smallest |path error| the logarithmic panel shows (m): smaller ones are drawn at it.
PATH_ERROR_FLOOR = 0.01
_REQUIREMENT_STYLES = ("--", ":", "-.")


def _path_family(leg: LegInfo) -> str | None:
    return next((family for family in HORIZONTAL_BY_NAME[leg.horizontal_mode].metrics if family in REQUIREMENT_LINES),
                None)


def _leg_rows(t: np.ndarray, leg: LegInfo) -> np.ndarray:
    """The samples of a time series within the leg's times (its start and end included)."""
    return (t >= leg.start_time) & (t <= leg.end_time)


def path_error_figure(log: Drawable, legs: Sequence[LegInfo], *, title: str,
                      requirements: Mapping[str, float] | None = None) -> Figure:
    """The true path error of every leg with geometry (figure_log's ``path_error``: the signed cross-track
    distance of a line, los, waypoints or rows leg, positive to the right; the distance to a circle minus
    its radius; the distance to a goto target), in the leg's colour: signed on a linear axis, and its
    magnitude on a log axis with a line at each bound of ``requirements`` (the mission's) that applies to
    the leg (REQUIREMENT_LINES), over the leg's times."""
    views = _views(log, legs)
    missing = [leg.index for leg in legs if _path_family(leg) is not None and leg.index not in views.path_legs]
    if missing:
        raise ValueError(f"the figure log was fed without the geometry of leg {', '.join(map(str, missing))}: "
                         "give the legs to FigureLog(legs=...) or summarize(..., legs=...)")
    log = views.series
    requirements = dict(requirements or {})
    figure, (signed, size) = _new_figure(2, 7.5, title)
    t, error = log.t, log["path_error"]
    drawn = False
    for leg in legs:
        family = _path_family(leg)
        rows = _leg_rows(t, leg)
        if family is None or not np.any(np.isfinite(error[rows])):
            continue
        drawn = True
        color = leg_color(leg.index)
        label = f"{leg.index}: {leg.name} ({leg.horizontal_mode})"
        _plot_series(signed, t[rows], error[rows], color=color, linewidth=1.2, label=label)
        _plot_series(size, t[rows], np.maximum(np.abs(error[rows]), PATH_ERROR_FLOOR), color=color, linewidth=1.2)
        for name, style in zip(REQUIREMENT_LINES[family], _REQUIREMENT_STYLES):
            if name in requirements:
                bound = float(requirements[name])
                size.plot([leg.start_time, leg.end_time], [bound, bound], color="black", linestyle=style, linewidth=1.1,
                          label=f"requirement {name} = {bound:g} m")
    signed.axhline(0.0, color="0.3", linewidth=0.8)
    size.set_yscale("log")
    bottom, top = size.get_ylim() if drawn else (PATH_ERROR_FLOOR, 1.0)
    size.set_ylim(max(bottom, PATH_ERROR_FLOOR * 0.8), max(top, 1.0))
    handles, labels = size.get_legend_handles_labels()
    unique = dict(zip(labels, handles))  # one legend entry per requirement
    _mark_legs(signed, legs, names=True)
    _mark_legs(size, legs, names=False)
    _finish_time_axis(signed, "path error (m)", "true path error of each leg: cross-track (+ right of the path), "
                                                 "radial (+ outside the circle), distance to a goto target")
    size.set_ylabel("|path error| (m, log)")
    size.grid(True, alpha=0.3, which="both")
    size.set_title(f"its size, with the mission's requirements (smaller than {PATH_ERROR_FLOOR:g} m drawn at "
                   f"{PATH_ERROR_FLOOR:g} m; the summary judges them after convergence or settling)", fontsize=10)
    if unique:
        size.legend(list(unique.values()), list(unique), loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8,
                    borderaxespad=0.0)
    if not drawn:
        signed.text(0.5, 0.5, "no leg of this run has a path (line, circle, goto, waypoints, rows)",
                    transform=signed.transAxes, ha="center", va="center", color="0.3")
    _place(figure, figure.axes)
    return figure


#: The estimate's band: this many of the filter's standard deviations.
SIGMA_BAND = 2.0


def estimate_figure(log: Drawable, legs: Sequence[LegInfo], *, title: str,
                    range_counts: Mapping[str, int] | None = None) -> Figure:
    """The estimate's true error x_est - x (north) and y_est - y (east) (m) against the filter's own
    +-SIGMA_BAND sigma band (sigma_x, sigma_y, shaded): an error that leaves the band often means the
    filter is overconfident. Its title counts the fixes by status, or for a run on LBL the ranges
    (``range_counts``: {status: count} of the run's ranges table)."""
    views = _views(log, legs)
    log = views.series
    figure, axes = _new_figure(2, 7.5, title)
    t = log.t
    for number, (axis, error, sigma, name) in enumerate(zip(axes, ("x_error", "y_error"), ("sigma_x", "sigma_y"),
                                                            ("north", "east"))):
        band_t, band_sigma = envelope(t, SIGMA_BAND * np.asarray(log[sigma], dtype=float))
        axis.fill_between(band_t, -band_sigma, band_sigma, color="tab:orange", alpha=0.3, linewidth=0.0,
                          label=f"\u00b1{SIGMA_BAND:g} {sigma} (the filter's)")
        _plot_series(axis, t, log[error], color="tab:blue", linewidth=1.0,
                     label=f"{error} = {'x' if name == 'north' else 'y'}_est - {'x' if name == 'north' else 'y'}")
        axis.axhline(0.0, color="0.3", linewidth=0.8)
        _mark_legs(axis, legs, names=number == 0)
        _finish_time_axis(axis, f"{name} error (m)")
    measured, counts = ("fixes", views.fix_counts) if range_counts is None else ("ranges", range_counts)
    listed = ", ".join(f"{count:,} {status}" for status, count in counts.items() if count) or "none"
    axes[0].set_title(f"error of the position estimate (true state) against its {SIGMA_BAND:g} sigma band; "
                      f"{measured}: {listed}", fontsize=10)
    _place(figure, figure.axes)
    return figure


#: Each figure's file name and how it is built from (log, legs, current, max_force, title, requirements).
_BUILDERS = {
    "plan.png": lambda log, legs, current, max_force, title, requirements: plan_figure(log, legs, current=current,
                                                                                      title=title),
    "depth_pitch.png": lambda log, legs, current, max_force, title, requirements: depth_pitch_figure(log, legs,
                                                                                                    title=title),
    "speeds.png": lambda log, legs, current, max_force, title, requirements: speeds_figure(log, legs, title=title),
    "thrusts.png": lambda log, legs, current, max_force, title, requirements: thrusts_figure(
        log, legs, max_force=max_force, title=title),
    "lyapunov.png": lambda log, legs, current, max_force, title, requirements: lyapunov_figure(log, legs,
                                                                                              title=title),
    "path_error.png": lambda log, legs, current, max_force, title, requirements: path_error_figure(
        log, legs, title=title, requirements=requirements),
    "estimate.png": lambda log, legs, current, max_force, title, requirements: estimate_figure(log, legs,
                                                                                              title=title),
}
#: The figures of a run (``figure_names`` gives those of one run), and with the map of a run on LBL ranges every
#: figure a run may write (those an output folder claims and clears).
FIGURE_NAMES = tuple(_BUILDERS)
ALL_FIGURE_NAMES = (*FIGURE_NAMES, GEOMETRY_FIGURE)
#: The figures only a run flown on acoustic positioning writes (its log has an estimate).
POSITIONING_FIGURES = ("estimate.png",)


def figure_names(log: Drawable, ranged: bool = False) -> tuple[str, ...]:
    """The figures of a run, in FIGURE_NAMES' order: every one, but POSITIONING_FIGURES only when the log
    has an estimate (a finite x_est), and GEOMETRY_FIGURE only for a run on LBL ranges (``ranged``)."""
    if isinstance(log, FigureLog):
        log = log.summary()
    plan = log.plan if isinstance(log, FigureSummary) else log
    return figure_names_for("x_est" in plan.columns and bool(np.any(np.isfinite(plan["x_est"]))), ranged)


def figure_names_for(estimated: bool, ranged: bool = False) -> tuple[str, ...]:
    """The figures of a run flown on an estimate (``estimated``: with [positioning]) or on the true state, on LBL
    ranges (``ranged``: with beacons) or not."""
    return tuple(name for name in FIGURE_NAMES if estimated or name not in POSITIONING_FIGURES) + (
        (GEOMETRY_FIGURE,) if ranged else ())


def mission_figure(name: str, log: Drawable, legs: Sequence[LegInfo], *, current: tuple[float, float, float],
                   max_force: np.ndarray, title: str, requirements: Mapping[str, float] | None = None,
                   beacons: Sequence[Sequence[float]] | None = None, beacon_names: Sequence[str] = (),
                   range_counts: Mapping[str, int] | None = None) -> Figure:
    """The figure ``name`` of ``FIGURE_NAMES`` (arguments as for :func:`write_mission_figures`; ``beacons``
    (x, y, z) and ``beacon_names`` those of an LBL [positioning], for GEOMETRY_FIGURE, and ``range_counts`` its
    ranges by status, which estimate.png counts instead of fixes)."""
    if name == "estimate.png" and range_counts is not None:
        return estimate_figure(log, legs, title=title, range_counts=range_counts)
    if name == GEOMETRY_FIGURE:
        from .geometry_figure import geometry_figure

        if beacons is None:
            raise ValueError(f"{GEOMETRY_FIGURE} maps the beacons of an LBL [positioning]; this run has none")
        return geometry_figure(log, legs, beacons=np.asarray(beacons, dtype=float), names=beacon_names, title=title)
    if name not in _BUILDERS:
        raise ValueError(f"no mission figure {name!r}; the figures are {', '.join(FIGURE_NAMES)}")
    return _BUILDERS[name](log, legs, current, max_force, title, requirements)


def render_mission_figure(name: str, log: Drawable, legs: Sequence[LegInfo], **figure) -> bytes:
    """The PNG of the figure ``name``, drawn here (keyword arguments as for :func:`mission_figure`), with
    Python's automatic garbage collection paused while it is built and drawn (``_collection_paused``)."""
    buffer = io.BytesIO()
    with _collection_paused():
        mission_figure(name, log, legs, **figure).savefig(buffer, dpi=DPI, format="png",
                                                          pil_kwargs={"compress_level": PNG_COMPRESSION})
    return buffer.getvalue()


@contextmanager
def _collection_paused():
    """No automatic garbage collection inside (it resumes after, if it was on): building and drawing a figure
    makes tens of thousands of matplotlib objects, whose allocations set off collections (about 940 for the
    tour's seven figures, 8 of them of every object of the process: numba's, pandas'...). Measured with
    gc.callbacks: 0.24 s of the 2.6 s of CPU of the tour's figures spent collecting, 0.10 s paused (about 40
    collections). The figure's objects are freed by the next collection after it."""
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def write_mission_figures(log: Drawable, legs: Sequence[LegInfo], *, current: tuple[float, float, float],
                          max_force: np.ndarray, title: str, out_dir: Path | OutputFolder,
                          requirements: Mapping[str, float] | None = None) -> list[Path]:
    """Write the figures of ``figure_names(log)`` into ``out_dir``: plan.png, depth_pitch.png, speeds.png,
    thrusts.png, lyapunov.png, path_error.png, and estimate.png for a run flown on positioning.

    ``current`` is the earth-frame current (north, east, down; m/s) drawn on the plan view, ``max_force``
    the limit of each thruster in the order port, starboard, fore, aft (N), ``requirements`` the mission's
    ``[requirements]`` (the bounds drawn on path_error.png). Drawn in this process, each file written
    atomically. Returns the paths written, in the order above.
    """
    log = _views(log, legs)  # once: a FigureLog's summary is not taken again for every figure
    with using(out_dir) as folder:
        return [folder.write_bytes(name, render_mission_figure(name, log, legs, current=current, max_force=max_force,
                                                               title=title, requirements=requirements))
                for name in figure_names(log)]
