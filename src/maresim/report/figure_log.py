"""A bounded summary of a tick log, fed in chunks, from which the mission figures are drawn.

A ten-hour mission logs millions of ticks; its figures need a few thousand points. ``FigureLog`` takes
the log in consecutive chunks (``add``: TickLogs with the same columns, in time order) and keeps, in
memory independent of the mission's length:

- **series** (the time plots): the ticks fall into buckets of ``width`` consecutive ticks (bucket k holds
  the ticks k*width .. (k+1)*width - 1 of the whole run); of each bucket, every series column's minimum
  and maximum, in the order they occurred, at the bucket's first and last time. The width starts at 1
  and doubles (two neighbouring buckets merged) whenever the run would need more than ``2 * bins``
  buckets, so that between ``bins`` and ``2 * bins`` are kept. Peaks survive (a one-tick spike is a
  bucket's maximum); a bucket without a finite value stays NaN, so gaps stay gaps.
- **plan** (the plan view): real rows, since minima and maxima of x and y taken apart are no path. Of
  the true path (x, y) and of the estimated one (x_est, y_est) apart, every tick that lies ``spacing`` or
  more from the last one kept (or where the path starts or stops being known); when ``2 * bins`` are
  kept, the spacing doubles and the kept rows are thinned again, at that tick, so that a long hold on
  the spot takes few rows and the transits keep their curves. Also the first and the last tick of every
  run of the ``leg`` column (legs start and end exactly where they did) and the run's last tick.
- **fixes** (the positioning fixes scattered on the plan view): the rows with a finite ``fix_x``, thinned
  in the same way per fix status (every status keeps its own stride, so that rare rejected fixes are not
  thinned with the many accepted ones), with the exact count of each status.

Every choice depends on a tick's index in the whole run only, never on where a chunk ended: feeding
the same log in chunks of any size gives identical arrays. The state is a few fixed arrays (about
2.3 MB with the default columns and bins, plus two rows per leg); ``add`` costs about 0.14 ms per
thousand rows (compiled passes over the chunk; 3.6 million rows, ten hours at 100 Hz, in 0.5 s).

``summary()`` gives a ``FigureSummary`` (three small TickLogs and the fix counts: picklable, to be sent
to a figure worker), which ``maresim.report.mission_figures`` draws as it draws a whole TickLog.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from ..sim.log import TickLog

#: The columns of the time plots of maresim.report.mission_figures.
SERIES_COLUMNS = ("z", "z_ref", "theta", "theta_ref", "u", "u_ref", "w", "w_ref", "q", "q_ref", "r", "r_ref",
                  "f_port", "f_starboard", "f_fore", "f_aft", "f_port_cmd", "f_starboard_cmd", "f_fore_cmd",
                  "f_aft_cmd", "V_vertical", "V_horizontal")
#: The columns of the plan view's paths (the true path by leg and the estimate).
PLAN_COLUMNS = ("t", "leg", "x", "y", "x_est", "y_est")
#: The columns of the fixes on the plan view (x, y: to show a rejected fix only near the vehicle).
FIX_COLUMNS = ("t", "fix_x", "fix_y", "fix_status", "x", "y")
#: Buckets kept: between BINS and 2 * BINS (maresim.report.mission_figures.ENVELOPE_BINS).
BINS = 2000


@dataclasses.dataclass(frozen=True, slots=True)
class FigureSummary:
    """What the mission figures draw: ``series`` (two rows per bucket: t, then the series columns),
    ``plan`` and ``fixes`` (real rows of their columns), ``fix_counts`` (every fix status label: how many
    fixes the whole run had), ``rows`` (ticks of the whole run)."""

    series: TickLog
    plan: TickLog
    fixes: TickLog
    fix_counts: dict[str, int]
    rows: int

    def __len__(self) -> int:
        return self.rows


@njit(cache=True, nogil=True)
def _fold(data, columns, t_column, first_row, width, count, low, high, low_first, t0, t1):
    """Fold the rows of ``data`` (ticks first_row, first_row + 1, ... of the run) into the buckets of
    ``width`` ticks; bucket j holds the ticks j * width .. (j + 1) * width - 1, ``count`` of them in use.
    Returns the new count. Ties keep the earlier tick, so the result is that of the whole run at once."""
    for i in range(data.shape[0]):
        j = (first_row + i) // width
        t = data[i, t_column]
        if j == count:
            count += 1
            t0[j] = t
            for c in range(columns.size):
                low[j, c] = np.nan
                high[j, c] = np.nan
                low_first[j, c] = True
        t1[j] = t
        for c in range(columns.size):
            value = data[i, columns[c]]
            if value != value:
                continue
            lowest, highest = low[j, c], high[j, c]
            if lowest != lowest:  # the bucket's first finite value
                low[j, c] = value
                high[j, c] = value
                low_first[j, c] = True
            elif value < lowest:
                low[j, c] = value
                low_first[j, c] = False  # the minimum now comes after the maximum
            elif value > highest:
                high[j, c] = value
                low_first[j, c] = True
    return count


@njit(cache=True, nogil=True)
def _moved(x, y, last_x, last_y, spacing):
    """Whether (x, y) is to be kept after (last_x, last_y): it lies ``spacing`` or more away, or one of the
    two is NaN and the other not (where a path starts or stops being known)."""
    if (x != x) != (last_x != last_x) or (y != y) != (last_y != last_y):
        return True
    return (x - last_x) ** 2 + (y - last_y) ** 2 >= spacing * spacing


@njit(cache=True, nogil=True)
def _thin_path(rows, order, count, spacing, px, py):
    """Keep of rows[:count] the first and every row ``spacing`` or more from the last kept; the count."""
    kept = 1
    for i in range(1, count):
        if _moved(rows[i, px], rows[i, py], rows[kept - 1, px], rows[kept - 1, py], spacing):
            rows[kept] = rows[i]
            order[kept] = order[i]
            kept += 1
    return kept


@njit(cache=True, nogil=True)
def _trace(data, columns, xcol, ycol, first_row, state, rows, order, count):
    """Append to rows[:count] (the ``columns`` of data, ``order`` the tick index) every row that lies
    state[0] (the spacing, m) or more from the last row kept, in x and y (columns of data; px, py in rows).
    When the buffer is full, the spacing doubles and the kept rows are thinned again (until a quarter is
    free, halving them by taking every other one if doubling cannot), so the rows kept depend on the ticks
    alone, never on where a chunk ended. Returns the count."""
    limit = rows.shape[0]
    px, py = state[1], state[2]
    for i in range(data.shape[0]):
        x, y = data[i, xcol], data[i, ycol]
        if count > 0 and not _moved(x, y, rows[count - 1, int(px)], rows[count - 1, int(py)], state[0]):
            continue
        if count == limit:
            tries = 0
            while count > (3 * limit) // 4 and tries < 64:
                state[0] *= 2.0
                count = _thin_path(rows, order, count, state[0], int(px), int(py))
                tries += 1
            if count > (3 * limit) // 4:
                half = 0
                for k in range(0, count, 2):
                    rows[half] = rows[k]
                    order[half] = order[k]
                    half += 1
                count = half
            if not _moved(x, y, rows[count - 1, int(px)], rows[count - 1, int(py)], state[0]):
                continue
        for c in range(columns.size):
            rows[count, c] = data[i, columns[c]]
        order[count] = first_row + i
        count += 1
    return count


class _Trace:
    """Rows of the plan columns where the point (x, y) moved ``spacing`` or more since the last row kept
    (the spacing doubling so that at most ``limit`` are kept)."""

    def __init__(self, columns: tuple[str, ...], x: str, y: str, limit: int, spacing: float = 0.01) -> None:
        self.rows = np.empty((limit, len(columns)))
        self.order = np.empty(limit, dtype=np.int64)
        self.count = 0
        self.x, self.y = x, y
        self.state = np.array([spacing, columns.index(x), columns.index(y)], dtype=np.float64)

    def add(self, data: np.ndarray, columns: np.ndarray, index, first_row: int) -> None:
        self.count = _trace(data, columns, index(self.x), index(self.y), first_row, self.state, self.rows,
                            self.order, self.count)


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
    """

    def __init__(self, bins: int = BINS, *, series: tuple[str, ...] = SERIES_COLUMNS,
                 plan: tuple[str, ...] = PLAN_COLUMNS, fixes: tuple[str, ...] = FIX_COLUMNS) -> None:
        if bins < 1:
            raise ValueError(f"bins = {bins}: must be at least 1")
        self.bins, self.limit = int(bins), 2 * int(bins)
        self.series_columns, self.plan_columns, self.fix_columns = tuple(series), tuple(plan), tuple(fixes)
        self.rows = 0
        self.width = 1
        self.count = 0  # buckets in use
        n = len(self.series_columns)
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
        missing = [name for name in (*self.series_columns, *self.plan_columns, *self.fix_columns)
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
        data = np.ascontiguousarray(chunk.data, dtype=np.float64)
        first = self.rows
        self.rows += m
        width = _width(self.rows, self.limit)
        while self.width < width:
            self._double()
        self.count = _fold(data, self._series_index, self._t, first, self.width, self.count, self.low,
                           self.high, self.low_first, self.t0, self.t1)
        ticks = first + np.arange(m)
        plan = data[:, self._plan_index]
        for path in self.paths:
            path.add(data, self._plan_index, chunk.columns.index, first)
        self._add_boundaries(data, plan, first)
        self.last = plan[-1].copy()
        fixes = np.flatnonzero(np.isfinite(data[:, self._fix_x]))
        if fixes.size:
            statuses = data[fixes, self._status]
            for status in np.unique(statuses):
                rows = fixes[statuses == status]
                sample = self.fix_samples.setdefault(int(status), _Sample(len(self.fix_columns), self.limit))
                sample.add(data[np.ix_(rows, self._fix_index)], ticks[rows])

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

    def _double(self) -> None:
        """Merge buckets 2j and 2j + 1 into bucket j: the width doubles."""
        n = self.count
        pairs = n // 2
        a, b = slice(0, 2 * pairs, 2), slice(1, 2 * pairs, 2)
        low_a, low_b, high_a, high_b = self.low[a], self.low[b], self.high[a], self.high[b]
        low_from_b = (low_b < low_a) | (np.isnan(low_a) & ~np.isnan(low_b))
        high_from_b = (high_b > high_a) | (np.isnan(high_a) & ~np.isnan(high_b))
        first = np.where(low_from_b == high_from_b, np.where(low_from_b, self.low_first[b], self.low_first[a]),
                         high_from_b)  # min from a and max from b: the min first
        merged = (np.where(low_from_b, low_b, low_a), np.where(high_from_b, high_b, high_a), first,
                  self.t0[a].copy(), self.t1[b].copy())
        for array, value in zip((self.low, self.high, self.low_first, self.t0, self.t1), merged):
            array[:pairs] = value
        if n % 2:  # the last bucket alone (partly filled): it becomes bucket pairs, unchanged
            for array in (self.low, self.high, self.low_first, self.t0, self.t1):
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
        series = TickLog(columns=("t", *self.series_columns), data=np.column_stack([t, values]),
                         categories=self._categories(self.series_columns))
        order = np.concatenate([*(p.order[:p.count] for p in self.paths), self.boundary_order, [self.rows - 1]])
        rows = np.concatenate([*(p.rows[:p.count] for p in self.paths), np.reshape(self.boundaries, (-1, len(self.plan_columns))),
                               self.last[None, :]])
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
        return FigureSummary(series=series, plan=plan, fixes=fixes, fix_counts=counts, rows=self.rows)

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


def summarize(log: TickLog, chunk: int = 6000, bins: int = BINS) -> FigureSummary:
    """The FigureSummary of a whole ``log`` fed in chunks of ``chunk`` rows."""
    figure_log = FigureLog(bins)
    for start in range(0, max(len(log), 1), chunk):
        figure_log.add(TickLog(columns=log.columns, data=log.data[start:start + chunk], categories=log.categories))
    return figure_log.summary()
