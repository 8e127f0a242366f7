"""A bounded summary of a tick log, fed in chunks, from which the mission figures are drawn.

A ten-hour mission logs millions of ticks; its figures need a few thousand points. ``FigureLog`` takes
the log in consecutive chunks (``add``: TickLogs with the same columns, in time order) and keeps, in
memory independent of the mission's length:

- **series** (the time plots): the SERIES_COLUMNS of the log and the DERIVED_COLUMNS computed from each
  tick's true state (the path error of the leg flown, from the legs given; the estimate's error). The
  ticks fall into buckets of ``width`` consecutive ticks (bucket k holds
  the ticks k*width .. (k+1)*width - 1 of the whole run); of each bucket, every series column's minimum
  and maximum, in the order they occurred, at the bucket's first and last time. The width starts at 1
  and doubles (two neighbouring buckets merged) whenever the run would need more than ``2 * bins``
  buckets, so that between ``bins`` and ``2 * bins`` are kept. Peaks survive (a one-tick spike is a
  bucket's maximum); a bucket without a finite value stays NaN, so gaps stay gaps.
- **plan** (the plan view): real rows, since minima and maxima of x and y taken apart are no path. Of
  the true path (x, y) and of the estimated one (x_est, y_est) apart, every tick that enters another
  cell of a square grid (or where the path starts or stops being known), so that the path drawn through
  them stays within a cell of the true one; the grid's spacing starts at 1 cm and doubles while more
  than ``2 * bins`` rows are kept, so that a long hold on the spot takes few rows and the transits keep
  their curves. Also the first and the last tick of every run of the ``leg`` column (legs start and end
  exactly where they did) and the run's last tick.
- **fixes** (the positioning fixes scattered on the plan view): the rows with a finite ``fix_x``; of each
  fix status every ``stride``-th fix, the stride doubling so that at most ``2 * bins`` are kept (every
  status its own stride, so that rare rejected fixes are not thinned with the many accepted ones); and
  the exact count of each status.

Every choice depends on the ticks and their index in the whole run, never on where a chunk ended: feeding
the same log in chunks of any size gives identical arrays (the cells of a grid are four cells of the
grid of half its spacing, so thinning the rows kept at the finer spacing gives those the coarser one
would have kept; only a path that still crosses cells on most ticks at a spacing of 10,000 km is halved
by count instead). The state is a few fixed arrays (about 2.4 MB with the default columns and bins, plus
two rows per leg); ``add`` is numpy over the chunk, with nothing to compile: the series are folded a row
per column, so that every reduction runs along contiguous ticks; about 0.35 ms of CPU per thousand rows of
a column-major chunk, 0.4 ms of a row-major one (the 600,001 ticks of the 6,000 s endurance mission in
chunks of 30,000: 0.2 s; 0.6-0.7 s when buckets were reduced over rows).

``summary()`` gives a ``FigureSummary`` (three small TickLogs and the fix counts: picklable, to be sent
to a figure worker), which ``maresim.report.mission_figures`` draws as it draws a whole TickLog.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..sim.legs import LegInfo
from ..sim.log import TickLog
from .metrics import leg_path_error

#: The columns of the time plots of maresim.report.mission_figures.
SERIES_COLUMNS = ("z", "z_ref", "theta", "theta_ref", "u", "u_ref", "w", "w_ref", "q", "q_ref", "r", "r_ref",
                  "f_port", "f_starboard", "f_fore", "f_aft", "f_port_cmd", "f_starboard_cmd", "f_fore_cmd",
                  "f_aft_cmd", "V_vertical", "V_horizontal", "sigma_x", "sigma_y")
#: Series computed from every tick's true state (``derived_series``) and kept as the log's columns are:
#: the true path error of the leg flown (maresim.report.metrics.leg_path_error: the signed cross-track
#: distance of a line, waypoints or rows leg, the distance to a circle minus its radius, the distance to
#: a goto target; NaN on a leg without geometry) and the estimate's error x_est - x, y_est - y (m; NaN
#: without positioning).
DERIVED_COLUMNS = ("path_error", "x_error", "y_error")
#: The columns of the plan view's paths (the true path by leg and the estimate).
PLAN_COLUMNS = ("t", "leg", "x", "y", "x_est", "y_est")
#: The columns of the fixes on the plan view (x, y: to show a rejected fix only near the vehicle).
FIX_COLUMNS = ("t", "fix_x", "fix_y", "fix_status", "x", "y")
#: Buckets kept: between BINS and 2 * BINS (also maresim.report.mission_figures.ENVELOPE_BINS).
BINS = 2000


@dataclasses.dataclass(frozen=True, slots=True)
class FigureSummary:
    """What the mission figures draw: ``series`` (two rows per bucket: t, then the series columns),
    ``plan`` and ``fixes`` (real rows of their columns), ``fix_counts`` (every fix status label: how many
    fixes the whole run had), ``rows`` (ticks of the whole run), ``path_legs`` (the indices of the legs
    whose geometry the series' path_error was computed from)."""

    series: TickLog
    plan: TickLog
    fixes: TickLog
    fix_counts: dict[str, int]
    rows: int
    path_legs: tuple[int, ...] = ()

    def __len__(self) -> int:
        return self.rows


def derived_series(log: TickLog, legs: Sequence[LegInfo]) -> np.ndarray:
    """The DERIVED_COLUMNS of every row of ``log`` (rows x 3), from its true x, y and its estimate; the
    path error of a row is that of the leg of ``legs`` whose index its ``leg`` column holds."""
    return _derived(log, legs).T


def _derived(log: TickLog, legs: Sequence[LegInfo]) -> np.ndarray:
    """derived_series as 3 x rows (a row per derived column, as FigureLog folds them)."""
    x, y, leg = log["x"], log["y"], log["leg"]
    derived = np.empty((len(DERIVED_COLUMNS), len(log)))
    path_error = derived[0]
    path_error[:] = np.nan
    by_index = {info.index: info for info in legs}
    flown = leg[np.flatnonzero(np.concatenate([[True], leg[1:] != leg[:-1]]))] if leg.size else leg  # each run's leg
    for index in np.unique(flown[np.isfinite(flown)]) if by_index else ():  # the legs of these rows, not all legs
        info = by_index.get(int(index))
        if info is not None:
            rows = np.flatnonzero(leg == index)
            if rows[-1] - rows[0] + 1 == rows.size:  # one run of rows (a leg flies once): views, not copies
                rows = slice(rows[0], rows[-1] + 1)
            path_error[rows] = leg_path_error(x[rows], y[rows], info, path_error[rows])
    np.subtract(log["x_est"], x, out=derived[1])
    np.subtract(log["y_est"], y, out=derived[2])
    return derived


def _merge(a: tuple, b: tuple) -> tuple:
    """(low, high, low_first) of two neighbouring buckets a, b (a earlier) taken as one. A tie keeps a's
    (the earlier tick); NaN (no finite value) gives way to a value."""
    low_a, high_a, first_a = a
    low_b, high_b, first_b = b
    low_from_b = (low_b < low_a) | (np.isnan(low_a) & ~np.isnan(low_b))
    high_from_b = (high_b > high_a) | (np.isnan(high_a) & ~np.isnan(high_b))
    first = np.where(low_from_b == high_from_b, np.where(low_from_b, first_b, first_a),
                     high_from_b)  # the minimum from a and the maximum from b: the minimum first
    return np.where(low_from_b, low_b, low_a), np.where(high_from_b, high_b, high_a), first


def _extremes(block: np.ndarray) -> tuple:
    """(low, high, low_first) of each bucket of ``block`` (columns x buckets x ticks; buckets x columns
    each): whether the first tick of the minimum comes no later than the first tick of the maximum (True
    for a bucket without a finite value, where neither is found)."""
    low, high = np.fmin.reduce(block, axis=2), np.fmax.reduce(block, axis=2)
    where_low = np.argmax(block == low[:, :, None], axis=2)
    where_high = np.argmax(block == high[:, :, None], axis=2)
    return low.T, high.T, (where_low <= where_high).T


def _buckets(values: np.ndarray, first_row: int, width: int) -> tuple[np.ndarray, tuple]:
    """The ticks of ``values`` (columns x ticks: ticks first_row, first_row + 1, ...) in buckets of ``width``
    ticks: the tick where each bucket starts, and its (low, high, low_first) (buckets x columns; see
    _extremes). A row per column, so that each bucket's ticks are contiguous (the reductions run along them)."""
    n, m = values.shape
    if width == 1:
        return np.arange(m), (values.T, values.T, np.ones((m, n), dtype=np.bool_))
    head = min(m, -first_row % width)  # the ticks that end the bucket the chunk begins inside
    whole = (m - head) // width
    tail = head + whole * width
    blocks = [(0, values[:, None, :head])] if head else []
    if whole:
        blocks.append((head, values[:, head:tail].reshape(n, whole, width)))
    if tail < m:
        blocks.append((tail, values[:, None, tail:]))
    starts = np.concatenate([begin + block.shape[2] * np.arange(block.shape[1]) for begin, block in blocks])
    extremes = [_extremes(block) for _, block in blocks]
    return starts, tuple(np.concatenate(parts) for parts in zip(*extremes))


#: The origin of the grid of the plan paths (m): far from any mission, so that no grid line but by chance
#: runs through a point a vehicle holds (a hold at y = 0 would cross a line through 0 at every spacing).
GRID_ORIGIN = (-7_654_321.123456789, -3_456_789.987654321)
#: The spacing of the grid of the plan paths (m): the finest, and the coarsest before halving by count.
SPACING = (0.01, 1e7)


def _cells(rows: np.ndarray, px: int, py: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    return (np.floor((rows[:, px] - GRID_ORIGIN[0]) / spacing), np.floor((rows[:, py] - GRID_ORIGIN[1]) / spacing))


def _differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a != b) & ~(np.isnan(a) & np.isnan(b))


class _Trace:
    """The rows of the plan columns where the point (x, y) enters another cell of a square grid (or starts
    or stops being known): a path drawn through them is within a cell of the true one. The grid's spacing
    starts at SPACING[0] and doubles while more than ``limit`` rows are kept; the cells of a spacing are
    four cells of half of it, so the rows kept at twice the spacing are those of the rows kept that enter
    another cell of it, and the rows kept are the same whatever the chunks were."""

    def __init__(self, columns: tuple[str, ...], x: str, y: str, limit: int) -> None:
        self.limit, self.spacing = limit, SPACING[0]
        self.px, self.py = columns.index(x), columns.index(y)
        self.rows = np.empty((0, len(columns)))
        self.order = np.empty(0, dtype=np.int64)

    @property
    def count(self) -> int:
        return self.rows.shape[0]

    def _entered(self, rows: np.ndarray) -> np.ndarray:
        """Of rows 1, 2, ... of ``rows``: whether its point is in another cell than the row before."""
        x, y = _cells(rows, self.px, self.py, self.spacing)
        return _differs(x[1:], x[:-1]) | _differs(y[1:], y[:-1])

    def add(self, plan: np.ndarray, first_row: int, previous: np.ndarray | None) -> None:
        """Take the plan rows of ticks first_row, first_row + 1, ...; ``previous`` is the plan row of the
        tick before them (None at the run's first tick, which is kept)."""
        if previous is None:
            moved = np.concatenate([[True], self._entered(plan)])
        else:
            moved = self._entered(np.concatenate([previous[None, :], plan]))
        self.rows = np.concatenate([self.rows, plan[moved]])
        self.order = np.concatenate([self.order, first_row + np.flatnonzero(moved)])
        while self.count > self.limit and self.spacing < SPACING[1]:
            self.spacing *= 2.0
            kept = np.concatenate([[True], self._entered(self.rows)])
            self.rows, self.order = self.rows[kept], self.order[kept]
        if self.count > self.limit:  # a path that crosses cells of any size on every tick: every other row
            self.rows, self.order = self.rows[::2], self.order[::2]


def _width(rows: int, limit: int) -> int:
    """The smallest power of two ``w`` with at most ``limit`` buckets of ``w`` ticks in ``rows`` ticks."""
    width = 1
    while -(-rows // width) > limit:
        width *= 2
    return width


class _Sample:
    """Rows of some columns at every ``stride``-th event (the ordinal of the event in the whole run, not
    in the chunk), the stride doubling so that at most ``limit`` are kept."""

    def __init__(self, columns: int, limit: int) -> None:
        self.limit, self.events, self.stride = limit, 0, 1
        self.rows = np.empty((0, columns))
        self.order = np.empty(0, dtype=np.int64)  # the tick index of every row kept
        self.ordinals = np.empty(0, dtype=np.int64)  # the event ordinal of every row kept

    def add(self, rows: np.ndarray, order: np.ndarray) -> None:
        ordinals = self.events + np.arange(len(rows))
        self.events += len(rows)
        stride = _width(self.events, self.limit)
        if stride != self.stride:
            kept = (self.ordinals % stride) == 0
            self.rows, self.order, self.ordinals = self.rows[kept], self.order[kept], self.ordinals[kept]
            self.stride = stride
        chosen = (ordinals % stride) == 0
        self.rows = np.concatenate([self.rows, rows[chosen]])
        self.order = np.concatenate([self.order, order[chosen]])
        self.ordinals = np.concatenate([self.ordinals, ordinals[chosen]])


class FigureLog:
    """Takes a run's tick log in consecutive chunks (``add``) and keeps the bounded summary the mission
    figures are drawn from (``summary``); see the module's description of what is kept.

    ``bins``: buckets of the time series kept (between ``bins`` and ``2 * bins``), and at most ``2 * bins``
    rows of each path and fixes of each status. The columns named are those every chunk must have.
    ``legs``: the run's legs with their geometry (their times are not used), for the true path error of
    DERIVED_COLUMNS (NaN on every tick without them).
    """

    def __init__(self, bins: int = BINS, *, legs: Sequence[LegInfo] = (), series: tuple[str, ...] = SERIES_COLUMNS,
                 plan: tuple[str, ...] = PLAN_COLUMNS, fixes: tuple[str, ...] = FIX_COLUMNS) -> None:
        if bins < 1:
            raise ValueError(f"bins = {bins}: must be at least 1")
        self.limit = 2 * int(bins)
        self.legs = tuple(legs)
        self.series_columns, self.plan_columns, self.fix_columns = tuple(series), tuple(plan), tuple(fixes)
        self.kept_columns = (*self.series_columns, *DERIVED_COLUMNS)  # the columns of the series kept
        self.rows = 0
        self.width = 1
        self.count = 0  # buckets in use
        n = len(self.kept_columns)
        self.low = np.full((self.limit, n), np.nan)
        self.high = np.full((self.limit, n), np.nan)
        self.low_first = np.ones((self.limit, n), dtype=np.bool_)
        self.t0, self.t1 = np.full(self.limit, np.nan), np.full(self.limit, np.nan)
        self.paths = (_Trace(self.plan_columns, "x", "y", self.limit),
                      _Trace(self.plan_columns, "x_est", "y_est", self.limit))
        self.boundaries: list[np.ndarray] = []  # plan rows at the ends of leg runs (as many as legs)
        self.boundary_order: list[int] = []
        self.last: np.ndarray | None = None  # the plan row of the last tick so far
        self.fix_samples: dict[int, _Sample] = {}
        self.columns: tuple[str, ...] | None = None
        self.categories: dict[str, tuple[str, ...]] = {}

    def __len__(self) -> int:
        return self.rows

    # --- feeding -------------------------------------------------------------------------------------

    def _bind(self, chunk: TickLog) -> None:
        self.columns, self.categories = chunk.columns, dict(chunk.categories)
        missing = [name for name in (*self.series_columns, *self.plan_columns, *self.fix_columns, "x_est", "y_est")
                   if name not in chunk.columns]
        if missing:
            raise KeyError(f"the log has no column {', '.join(sorted(set(missing)))} that the figures draw")
        index = chunk.columns.index
        self._series_index = np.array([index(name) for name in self.series_columns], dtype=np.int64)
        self._plan_index = np.array([index(name) for name in self.plan_columns], dtype=np.int64)
        self._fix_index = np.array([index(name) for name in self.fix_columns], dtype=np.int64)
        self._t, self._leg, self._fix_x = index("t"), index("leg"), index("fix_x")
        self._status = index("fix_status")

    def add(self, chunk: TickLog) -> None:
        """Take the next ``len(chunk)`` ticks of the run (the same columns as every chunk before)."""
        if self.columns is None:
            self._bind(chunk)
        elif chunk.columns != self.columns:
            raise ValueError("a chunk of other columns than the log's first chunk")
        m = len(chunk)
        if m == 0:
            return
        data = np.asarray(chunk.data, dtype=np.float64)
        first = self.rows
        self.rows += m
        width = _width(self.rows, self.limit)
        while self.width < width:
            self._double()
        series = np.empty((len(self.kept_columns), m))  # a row per column (see _buckets)
        for row, column in enumerate(self._series_index):
            series[row] = data[:, column]
        series[len(self._series_index):] = _derived(chunk, self.legs)
        self._fold(series, data[:, self._t], first)
        plan = data[:, self._plan_index]
        for path in self.paths:
            path.add(plan, first, self.last)
        self._add_boundaries(data, plan, first)
        self.last = plan[-1].copy()
        fixes = np.flatnonzero(np.isfinite(data[:, self._fix_x]))
        if fixes.size:
            statuses = data[fixes, self._status]
            for status in np.unique(statuses):
                rows = fixes[statuses == status]
                sample = self.fix_samples.setdefault(int(status), _Sample(len(self.fix_columns), self.limit))
                sample.add(data[np.ix_(rows, self._fix_index)], first + rows)

    def _add_boundaries(self, data: np.ndarray, plan: np.ndarray, first: int) -> None:
        """Keep the first and the last tick of every run of the leg column."""
        leg = data[:, self._leg]
        before = np.concatenate([[self.last[self.plan_columns.index("leg")]] if self.last is not None
                                 else [np.nan], leg[:-1]])
        changed = ~((leg == before) | (np.isnan(leg) & np.isnan(before)))
        if self.last is None:
            changed[0] = True
        for i in np.flatnonzero(changed):
            if i == 0 and self.last is not None:
                self.boundaries.append(self.last)  # the previous run's last tick, from the last chunk
                self.boundary_order.append(first - 1)
            elif i > 0:
                self.boundaries.append(plan[i - 1].copy())
                self.boundary_order.append(first + i - 1)
            self.boundaries.append(plan[i].copy())
            self.boundary_order.append(first + i)

    def _fold(self, values: np.ndarray, t: np.ndarray, first: int) -> None:
        """Fold the series ``values`` (columns x ticks) of ticks first, first + 1, ... into the buckets (the first one into
        the last bucket kept when that one is not full)."""
        starts, (low, high, low_first) = _buckets(values, first, self.width)
        ends = np.append(starts[1:], len(t)) - 1
        at = self.count
        if first % self.width:  # the chunk goes on with the last bucket kept
            at -= 1
            last = (self.low[at], self.high[at], self.low_first[at])
            self.low[at], self.high[at], self.low_first[at] = _merge(last, (low[0], high[0], low_first[0]))
            self.t1[at] = t[ends[0]]
            starts, ends, low, high, low_first = starts[1:], ends[1:], low[1:], high[1:], low_first[1:]
            at += 1
        n = len(starts)
        self.low[at:at + n], self.high[at:at + n], self.low_first[at:at + n] = low, high, low_first
        self.t0[at:at + n], self.t1[at:at + n] = t[starts], t[ends]
        self.count = at + n

    def _double(self) -> None:
        """Merge buckets 2j and 2j + 1 into bucket j: the width doubles."""
        n = self.count
        pairs = n // 2
        a, b = slice(0, 2 * pairs, 2), slice(1, 2 * pairs, 2)
        merged = (*_merge((self.low[a], self.high[a], self.low_first[a]),
                          (self.low[b], self.high[b], self.low_first[b])), self.t0[a].copy(), self.t1[b].copy())
        arrays = (self.low, self.high, self.low_first, self.t0, self.t1)
        for array, value in zip(arrays, merged):
            array[:pairs] = value
        if n % 2:  # the last bucket alone (partly filled): it becomes bucket pairs, unchanged
            for array in arrays:
                array[pairs] = array[n - 1]
        self.count = pairs + n % 2
        self.width *= 2

    # --- reading -------------------------------------------------------------------------------------

    def summary(self) -> FigureSummary:
        """The summary of the ticks so far (arrays copied: feeding on does not change it)."""
        if self.columns is None:
            raise ValueError("no chunk has been added: there is nothing to draw")
        n = self.count
        low, high, low_first = self.low[:n], self.high[:n], self.low_first[:n, :]
        if self.width == 1:  # one tick per bucket: the ticks themselves
            values, t = low.copy(), self.t0[:n].copy()
        else:
            values = np.empty((2 * n, low.shape[1]))
            values[0::2] = np.where(low_first, low, high)
            values[1::2] = np.where(low_first, high, low)
            t = np.empty(2 * n)
            t[0::2], t[1::2] = self.t0[:n], self.t1[:n]
        series = TickLog(columns=("t", *self.kept_columns), data=np.column_stack([t, values]),
                         categories=self._categories(self.series_columns))
        last = np.reshape([] if self.last is None else self.last, (-1, len(self.plan_columns)))  # none: no tick
        order = np.concatenate([*(p.order for p in self.paths), self.boundary_order,
                                np.arange(self.rows - len(last), self.rows)])
        rows = np.concatenate([*(p.rows for p in self.paths), np.reshape(self.boundaries, (-1, len(self.plan_columns))),
                               last])
        order, unique = np.unique(order, return_index=True)
        plan = TickLog(columns=self.plan_columns, data=rows[unique], categories=self._categories(self.plan_columns))
        samples = list(self.fix_samples.values())
        fix_rows = np.concatenate([np.empty((0, len(self.fix_columns)))] + [s.rows for s in samples])
        fix_order = np.concatenate([np.empty(0, dtype=np.int64)] + [s.order for s in samples])
        fixes = TickLog(columns=self.fix_columns, data=fix_rows[np.argsort(fix_order, kind="stable")],
                        categories=self._categories(self.fix_columns))
        labels = self.categories.get("fix_status")
        counts = {(labels[code] if labels and 0 <= code < len(labels) else str(code)): sample.events
                  for code, sample in sorted(self.fix_samples.items())}
        return FigureSummary(series=series, plan=plan, fixes=fixes, fix_counts=counts, rows=self.rows,
                             path_legs=tuple(leg.index for leg in self.legs))

    def _categories(self, columns: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
        return {name: labels for name, labels in self.categories.items() if name in columns}

    def nbytes(self) -> int:
        """The memory the summary's state holds (bytes)."""
        arrays = [self.low, self.high, self.low_first, self.t0, self.t1, *self.boundaries]
        for path in self.paths:
            arrays += [path.rows, path.order]
        for sample in self.fix_samples.values():
            arrays += [sample.rows, sample.order, sample.ordinals]
        return sum(array.nbytes for array in arrays)


def summarize(log: TickLog, chunk: int = 6000, bins: int = BINS, legs: Sequence[LegInfo] = ()) -> FigureSummary:
    """The FigureSummary of a whole ``log`` fed in chunks of ``chunk`` rows (``legs``: as for FigureLog)."""
    figure_log = FigureLog(bins, legs=legs)
    for piece in log.chunks(chunk) if len(log) else (log,):  # an empty log still names its columns
        figure_log.add(piece)
    return figure_log.summary()
