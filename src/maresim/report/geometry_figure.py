"""``geometry.png``: the beacons' geometry of an LBL mission, as the horizontal dilution of precision over the
mission area (maresim.navigation.dilution), with the beacons, the planned path and the flown track.

A plan view as ``plan.png`` draws it (north x up, east y right, equal scale). The HDOP is drawn as a colour
map on a logarithmic scale clipped to HDOP_RANGE (1 to 10: where it is infinite, on the line through the
beacons when only two see the vehicle, it has the colour of 10), with contour lines at HDOP_CONTOURS; over it the beacons (labelled
triangles), each leg's planned path (dashed, from the leg's plan geometry: maresim.control.plan_geometry),
the true track (solid) and the estimate's track (dotted). The map is computed at one depth (the HDOP
depends on it through the slant of the ranges).

Two layers: :func:`geometry_map_figure` from plain arrays; :func:`geometry_figure` from a run's log and
legs (as the other mission figures take them). :func:`geometry_grid` is the map's data alone.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..guidance.registry import leg_plan
from ..navigation.dilution import checked_beacons, horizontal_dop
from ..output_folder import OutputFolder, using
from ..sim.legs import LegInfo
from .figure_base import DPI, GEOMETRY_COLOR, GEOMETRY_FIGURE, PNG_COMPRESSION, Drawable
from .figure_base import figure_views as _views, titled_figure as _figure

#: The figure's file name in a run's folder (one of the run's figures: maresim.report.mission_figures).
GEOMETRY_NAME = GEOMETRY_FIGURE
#: The colour scale's range of HDOP (log scale): smaller values have the colour of the first, larger ones
#: (and inf) that of the second.
HDOP_RANGE = (1.0, 10.0)
#: HDOP values drawn as contour lines.
HDOP_CONTOURS = (1.5, 2.0, 5.0)
#: The map's cells along its longer side.
GRID_CELLS = 240
#: Margin of the map around the beacons and paths: this fraction of the larger span, at least MARGIN_MIN (m): wide
#: enough to show the geometry worsening beyond the beacons (the HDOP doubles about a span outside them).
MARGIN_FRACTION, MARGIN_MIN = 0.35, 20.0
#: The labelled values of the colour bar.
COLORBAR_TICKS = (1.0, 1.5, 2.0, 3.0, 5.0, 10.0)
#: The map's height and its width's range (inches), before the margins.
MAP_HEIGHT, MAP_WIDTH = 7.0, (5.0, 11.0)
#: The colour map of the HDOP (pale: good geometry; dark red: bad).
COLORMAP = "YlOrRd"

#: A path on the map: (x north, y east) points, as an (m, 2) array (or anything np.asarray makes one of).
Path2 = np.ndarray


def _points(path) -> np.ndarray:
    points = np.asarray(path, dtype=float).reshape(-1, 2)
    return points[np.isfinite(points).all(axis=1)]


def map_extent(beacons, paths: Sequence = ()) -> tuple[float, float, float, float]:
    """(north_min, north_max, east_min, east_max) of the map: the beacons and every path's finite points,
    with a margin of MARGIN_FRACTION of the larger span (at least MARGIN_MIN) on every side."""
    beacons = checked_beacons(beacons)
    points = np.concatenate([beacons[:, :2], *(_points(path) for path in paths)])
    if points.size == 0:
        raise ValueError("the geometry map needs at least one beacon or one point of a path")
    low, high = points.min(axis=0), points.max(axis=0)
    margin = max(MARGIN_FRACTION * float(np.max(high - low)), MARGIN_MIN)
    return low[0] - margin, high[0] + margin, low[1] - margin, high[1] + margin


def geometry_grid(beacons, depth: float, extent: tuple[float, float, float, float],
                  cells: int = GRID_CELLS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(north, east, hdop)``: the centres of the map's cells (north along the map's rows, east along its
    columns; square cells, ``cells`` along the longer side of ``extent``, as map_extent gives it) and the
    HDOP at each, ``hdop[i, j]`` at (north[i], east[j]) (horizontal_dop, unclipped: inf on a baseline)."""
    north_min, north_max, east_min, east_max = (float(value) for value in extent)
    if not (north_max > north_min and east_max > east_min):
        raise ValueError(f"extent = {extent!r}: must be (north_min, north_max, east_min, east_max) with min < max")
    if int(cells) < 2:
        raise ValueError(f"cells = {cells!r}: must be at least 2")
    size = max(north_max - north_min, east_max - east_min) / int(cells)
    north = north_min + size * (np.arange(max(1, round((north_max - north_min) / size))) + 0.5)
    east = east_min + size * (np.arange(max(1, round((east_max - east_min) / size))) + 0.5)
    return north, east, horizontal_dop(beacons, north[:, None], east[None, :], depth)


def geometry_map_figure(beacons, names: Sequence[str], *, depth: float, planned: Sequence[Path2] = (),
                        track: Path2 | None = None, estimate: Path2 | None = None, title: str = "") -> Figure:
    """The geometry map (module docstring) of ``beacons`` ((n, 3): x, y, z NED, m) called ``names``, at the
    vehicle's ``depth`` (m); ``planned``: the planned path as polylines of (x, y) points; ``track`` and
    ``estimate``: the true and the estimated track as (x, y) points (NaN points left out). The map spans
    all of them (map_extent). The HDOP image is the axes' first image (its array: the clipped HDOP of
    geometry_grid, rows north)."""
    beacons = checked_beacons(beacons)
    names = [str(name) for name in names]
    if len(names) != len(beacons):
        raise ValueError(f"{len(names)} beacon names for {len(beacons)} beacons: give one name per beacon")
    paths = [*planned, *(path for path in (track, estimate) if path is not None)]
    extent = map_extent(beacons, paths)
    north, east, hdop = geometry_grid(beacons, depth, extent)
    shown = np.clip(hdop, *HDOP_RANGE)  # inf (a baseline) has the colour of the top of the range
    figure = _figure(*_figure_size(extent), title)
    axis = figure.subplots()
    half = 0.5 * (north[1] - north[0] if north.size > 1 else east[1] - east[0])
    image = axis.imshow(shown, origin="lower", extent=(east[0] - half, east[-1] + half, north[0] - half,
                                                       north[-1] + half),
                        cmap=COLORMAP, norm=LogNorm(*HDOP_RANGE), interpolation="nearest", zorder=0)
    colorbar = figure.colorbar(image, ax=axis, extend="both", fraction=0.04, pad=0.02)
    colorbar.set_ticks(COLORBAR_TICKS, labels=[f"{tick:g}" for tick in COLORBAR_TICKS])
    colorbar.minorticks_off()
    colorbar.set_label(f"HDOP (log scale, clipped to {HDOP_RANGE[0]:g}-{HDOP_RANGE[1]:g})")
    lines = axis.contour(east, north, shown, levels=list(HDOP_CONTOURS), colors="0.25", linewidths=0.8, zorder=1)
    axis.clabel(lines, fmt="%g", fontsize=7)
    handles = [Line2D([], [], color="0.25", linewidth=0.8,
                      label=f"HDOP {', '.join(f'{level:g}' for level in HDOP_CONTOURS)}")]
    for number, path in enumerate(planned):
        points = _points(path)
        axis.plot(points[:, 1], points[:, 0], linestyle="--", color=GEOMETRY_COLOR, linewidth=1.0, zorder=2,
                  label="planned path" if number == 0 else None)
    if track is not None:
        points = _points(track)
        axis.plot(points[:, 1], points[:, 0], color="black", linewidth=1.4, zorder=3, label="flown (true) track")
    if estimate is not None:
        points = _points(estimate)
        axis.plot(points[:, 1], points[:, 0], color="tab:blue", linestyle=":", linewidth=1.4, zorder=3,
                  label="estimated track")
    axis.plot(beacons[:, 1], beacons[:, 0], linestyle="none", marker="^", markersize=10, color="white",
              markeredgecolor="black", zorder=4, label="beacons")
    for (x, y, z), name in zip(beacons, names):
        axis.annotate(f"{name} ({z:g} m)", xy=(y, x), xytext=(6.0, 6.0), textcoords="offset points", fontsize=8,
                      zorder=4, bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 1.0})
    drawn, labels = axis.get_legend_handles_labels()
    axis.set_xlim(extent[2], extent[3])
    axis.set_ylim(extent[0], extent[1])
    axis.set_aspect("equal", adjustable="box")
    axis.set_xlabel("east y (m)")
    axis.set_ylabel("north x (m)")
    axis.set_title(f"horizontal dilution of precision (HDOP) at {depth:.1f} m depth\n"
                   "position error ~ HDOP x range sigma", fontsize=10)
    axis.legend([*handles, *drawn], [handles[0].get_label(), *labels], loc="upper left",
                bbox_to_anchor=(0.0, -0.08), fontsize=8, ncols=3, borderaxespad=0.0)
    width, height = figure.get_size_inches()
    figure.subplots_adjust(left=0.9 / width, right=1.0 - 0.8 / width, top=1.0 - 0.95 / height,
                           bottom=1.45 / height)
    return figure


def _figure_size(extent: tuple[float, float, float, float]) -> tuple[float, float]:
    """(width, height) in inches: the map MAP_HEIGHT high (narrower for a map wider than long), as wide as
    its aspect makes it within MAP_WIDTH, plus room for the axes' labels, the colour bar and the legend."""
    north = extent[1] - extent[0]
    east = extent[3] - extent[2]
    height = min(MAP_HEIGHT, MAP_WIDTH[1] * north / east)
    width = min(max(height * east / north, MAP_WIDTH[0]), MAP_WIDTH[1])
    return width + 2.4, height + 2.2


def planned_paths(legs: Sequence[LegInfo]) -> list[np.ndarray]:
    """Every leg's planned path as (x, y) polylines, as its mode's plan geometry declares it
    (maresim.control.plan_geometry): its polylines and its circles' rings, in leg order."""
    paths = []
    for leg in legs:
        plan = leg_plan(leg.horizontal_mode, leg.geometry)
        if plan is None:
            continue
        paths.extend(np.asarray(line.points, dtype=float) for line in plan.polylines)
        paths.extend(np.asarray(circle.ring(), dtype=float) for circle in plan.circles)
    return paths


def geometry_figure(log: Drawable, legs: Sequence[LegInfo], *, beacons, names: Sequence[str],
                    depth: float | None = None, title: str) -> Figure:
    """geometry_map_figure of a run: its legs' planned paths (planned_paths), the true track x, y and the
    estimate x_est, y_est of ``log`` (a TickLog or the figure log's summary: its plan rows), at ``depth``
    (m), by default the median of the log's true depth z (its time series: a summary's bucket extremes)."""
    views = _views(log)
    if depth is None:
        z = np.asarray(views.series["z"], dtype=float)
        z = z[np.isfinite(z)]
        if z.size == 0:
            raise ValueError("the log has no finite depth z to draw the geometry map at: give depth=")
        depth = float(np.median(z))
    plan = views.plan
    track = np.column_stack([plan["x"], plan["y"]])
    estimate = np.column_stack([plan["x_est"], plan["y_est"]]) if "x_est" in plan.columns else None
    if estimate is not None and not np.isfinite(estimate).any():
        estimate = None
    return geometry_map_figure(beacons, names, depth=depth, planned=planned_paths(legs), track=track,
                               estimate=estimate, title=title)


def render_geometry_figure(figure: Figure) -> bytes:
    """The PNG of ``figure`` at the mission figures' DPI and compression."""
    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESSION})
    return buffer.getvalue()


def write_geometry_figure(figure: Figure, out_dir: Path | OutputFolder) -> Path:
    """Write ``figure`` (geometry_figure's) as GEOMETRY_NAME into ``out_dir`` (atomically); its path."""
    with using(out_dir) as folder:
        return folder.write_bytes(GEOMETRY_NAME, render_geometry_figure(figure))
