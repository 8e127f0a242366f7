"""What every mission figure shares (maresim.report.mission_figures, maresim.report.geometry_figure): what they are
drawn from, their resolution, compression and colour of planned geometry, a titled figure on its own canvas, and
the views of a log they draw."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..sim.legs import LegInfo  # noqa: E402
from ..sim.log import TickLog  # noqa: E402
from .figure_log import DERIVED_COLUMNS, SERIES_COLUMNS, FigureLog, FigureSummary, derived_series  # noqa: E402

#: What the figures are drawn from: a whole tick log, or the bounded summary of one (maresim.report.figure_log).
Drawable = TickLog | FigureSummary | FigureLog
DPI = 110
#: zlib level of the PNGs (1: fastest; the figures are mostly flat colour, so it costs little size).
PNG_COMPRESSION = 1
#: The colour of planned geometry (lines, circles, tolerance circles) on the plan view.
GEOMETRY_COLOR = "0.15"
#: The map of the beacons' geometry a run on LBL ranges writes (maresim.report.geometry_figure).
GEOMETRY_FIGURE = "geometry.png"


def titled_figure(width: float, height: float, title: str) -> Figure:
    """A figure titled ``title`` at the PNG's DPI on its own Agg canvas, so that its renderer (made once for
    measuring the legends) is the one savefig draws with."""
    figure = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(figure)
    figure.suptitle(title, y=1.0 - 0.08 / height, va="top")
    return figure


def figure_views(log: Drawable, legs: Sequence[LegInfo] = ()) -> FigureSummary:
    """What the figures draw from ``log``: a whole TickLog is its own plan and fixes, and its series
    columns with the DERIVED_COLUMNS of figure_log computed from it (the path error from ``legs``); a
    FigureLog (maresim.report.figure_log) gives its bounded summary, whose derived series are those of
    the legs it was given."""
    if isinstance(log, FigureLog):
        log = log.summary()
    if isinstance(log, FigureSummary):
        return log
    fixes = np.isfinite(log["fix_x"]) if "fix_x" in log.columns else np.zeros(len(log), dtype=bool)
    counts = {}
    if np.any(fixes):
        labels = log.categories["fix_status"]
        codes = np.bincount(log["fix_status"][fixes].astype(np.int64), minlength=len(labels))
        counts = {labels[code]: int(count) for code, count in enumerate(codes) if count}
    names = ("t", *(name for name in SERIES_COLUMNS if name in log.columns))
    series = TickLog(columns=(*names, *DERIVED_COLUMNS),
                     data=np.column_stack([*(log[name] for name in names), derived_series(log, legs)]),
                     categories={name: labels for name, labels in log.categories.items() if name in names})
    return FigureSummary(series=series, plan=log, fixes=log, fix_counts=counts, rows=len(log),
                         path_legs=tuple(leg.index for leg in legs))
