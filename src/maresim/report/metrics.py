"""Per-leg accuracy figures of a flown mission, computed from the tick log and the leg descriptions alone.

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
    force was clamped); ``thrust_effort``: the RMS of the applied thrusts, each over its thruster's
    ``max_force``, over the leg's ticks and the four thrusters, sqrt(mean_t mean_i (f_i / max_force_i)^2)
    (0: no thrust; 1: every thruster at its limit all the time; NaN thrusts left out).
depth legs (``vertical_mode == "depth"``), with the error e = z - z_ref
    ``depth_rms``, ``depth_max_abs`` over the ticks from ``SETTLING_TIME`` after the leg's start;
    ``depth_overshoot``: the largest excursion beyond z_ref on the far side from where the leg started,
    over the whole leg, 0.0 if none (see ``_LegFigures._overshoot``); ``time_to_depth``: the first tick with
    |e| <= ``DEPTH_TOLERANCE``; ``time_to_depth_settled``: the first tick from which |e| stays
    <= ``DEPTH_TOLERANCE`` to the end of the leg.
legs with a pitch reference (vertical mode depth, heave or pitch), e = wrap(theta - theta_ref)
    ``pitch_rms``, ``pitch_max_abs`` (rad) and ``pitch_rms_deg``, ``pitch_max_abs_deg`` over the ticks
    from ``SETTLING_TIME`` after the leg's start.
line legs (modes line and los), with e the path error (the log's ``cross_track``; on a leg flown on
estimates, the true one from x, y and the leg's geometry)
    ``time_to_converge``: the first tick with |e| <= ``CONVERGENCE_DISTANCE``; ``cross_track_rms`` and
    ``cross_track_max`` of |e| over every tick from that one to the end of the leg, so that a later
    excursion counts (None if it never came that close); ``time_to_proximity``: the first tick in the
    proximity phase; ``proximity_fraction``: the fraction of all the leg's ticks in the proximity phase.
waypoints and rows legs (families ``segments`` and ``rows``), on the true track (see ``_Segments``)
    the line figures of each straight (each segment of a waypoints leg, each row of a rows leg) over its
    own ticks, as lists in the order flown: ``segment_time_to_converge``, ``segment_cross_track_rms``,
    ``segment_cross_track_max`` (``row_...`` for rows); the turns between two straights apart, as lists:
    ``turn_time`` (s) and ``turn_overshoot`` (m), and ``turn_overshoot_max``; the leg's
    ``time_to_converge`` (of its first straight to converge), ``cross_track_rms`` and ``cross_track_max``
    over the converged ticks of all its straights (the turns left out), ``time_to_proximity`` and
    ``proximity_fraction`` as a line leg's.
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
legs flown on an estimate (a mission with [positioning]), with e = (x_est - x, y_est - y) the true error of
the estimate, over every tick of the leg with a finite one (see ``_Navigation``)
    ``estimation_error_rms``, ``estimation_error_max`` of |e|; ``estimation_error_within_own_95_fraction``:
    the fraction of those ticks (with finite sigmas) at which (e_x / sigma_x)^2 + (e_y / sigma_y)^2 <=
    ``CHI2_2DOF_95`` (the filter's own 95 % region: the log has no cross-covariance); the fixes' counts
    and fractions.
legs of a run with a table of acoustic ranges (``figures(..., ranges=...)``: ``range_columns``, ``range_figures``), by each
range's emission time ``t_emit`` in [start_time, end_time) ([start_time, end_time] for the last leg)
    ``ranges_received`` (accepted, rejected, reset or unused: a reply arrived), ``ranges_rejected`` ("rejected"),
    ``ranges_lost`` ("lost" and "beyond_range").

Streaming: the figures are accumulated block by block of rows (``LegFiguresAccumulator``), so that a run
may feed its log in consecutive chunks in time order with memory independent of its length: nothing per
tick is kept but the bounded buffer of ``hold_p95`` (see ``_Largest``) and, for a rows leg, the coverage
grid (bounded by the survey area). ``leg_metrics`` and ``mission_summary`` feed the whole log as one
chunk. The rows of a leg are those whose ``leg`` column equals its index. The settling windows
(``t >= start + SETTLING_TIME``) take the ``t`` of the leg's first row as its start: that is
``LegInfo.start_time`` as the loop records it (checked on every shipped mission, tests/test_metrics_stream.py);
the ``time_to_*`` figures subtract the start time of the legs as flown. Sums of squares are added chunk
by chunk, so a chunked run equals the whole-log one to rounding (about 1e-15 relative); counts, maxima,
first times, settling times, the segment each tick belongs to, the turns and laps do not depend on the
chunking at all. The ranges table is not streamed: it is counted whole, when the figures are asked for
(its rows are per ping, not per tick). The definitions are stated for users in docs/missions.md ("The
summary's figures of a path", "The summary's figures of navigation").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..model.vehicle import THRUSTER_NAMES

from ..sim.tables import RANGE_STATUSES, RANGES_LOST, RANGES_RECEIVED
from ..sim.log import TickLog
from ..control.mode import FIGURES
from ..control.vertical_modes import BY_NAME as VERTICAL_BY_NAME
from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from ..sim.legs import GUIDANCE_PHASES, LegInfo

#: Depth and pitch errors are measured from this long after a leg starts (s): the transient is left out.
SETTLING_TIME = 10.0
#: A depth is reached when |z - z_ref| is within this (m).
DEPTH_TOLERANCE = 0.05
#: A path is reached at the first tick within this of it (m): its cross-track figures run from there to the end.
CONVERGENCE_DISTANCE = 1.0
#: Holding accuracy of a goto leg is measured from this long after first reaching proximity (s).
HOLD_SETTLING_TIME = 60.0
#: A commanded force counts as saturated when |f_cmd| > max_force + this (N).
SATURATION_TOLERANCE = 1e-9
#: The grid on which coverage samples the survey rectangle (m).
COVERAGE_STEP = 0.5
#: The ticks a waypoints or rows leg first looks through for the end of a segment (then twice as many, ...).
FIRST_WINDOW = 256
#: Coverage fixes its thinning stride from the median spacing of at least this many track samples (the
#: first chunk or chunks of the leg that hold them, or the whole leg if it is shorter).
COVERAGE_STRIDE_SAMPLES = 2048
#: The 95 % quantile of the chi-square distribution of 2 degrees of freedom, -2 ln 0.05 = 5.991: the
#: filter's own 95 % region of a horizontal error (estimation_error_within_own_95_fraction).
CHI2_2DOF_95 = -2.0 * math.log(0.05)


def _number(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _since(time: float | None, start: float) -> float | None:
    return None if time is None else _number(time - start)


def wrap_angles(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi), element by element."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _code(log: TickLog, column: str, label: str, default: tuple[str, ...]) -> int:
    labels = log.categories.get(column, default)
    return labels.index(label) if label in labels else default.index(label)


def _checked_max_force(max_force) -> np.ndarray:
    max_force = np.asarray(max_force, dtype=float).reshape(-1)
    if max_force.size != len(THRUSTER_NAMES):
        raise ValueError(f"max_force has {max_force.size} entries: must have one per thruster "
                         f"({', '.join(THRUSTER_NAMES)})")
    return max_force


def _clamped(log: TickLog, rows, max_force: np.ndarray) -> np.ndarray:
    """Per row of ``log[rows]``: whether any |f_<thruster>_cmd| exceeds its max_force (checked)."""
    clamped = np.zeros(log.t[rows].shape, dtype=bool)
    for name, limit in zip(THRUSTER_NAMES, max_force + SATURATION_TOLERANCE):
        clamped |= np.abs(log[f"f_{name}_cmd"][rows]) > limit
    return clamped


def _effort_square(log: TickLog, rows, max_force: np.ndarray) -> tuple[float, int]:
    """The sum over the rows of ``log[rows]`` and the thrusters of (f_<thruster> / max_force)^2 (applied thrusts),
    and the count of its terms (NaN thrusts, as on a run's last row, left out)."""
    square, count = 0.0, 0
    for name, limit in zip(THRUSTER_NAMES, max_force):
        shares = log[f"f_{name}"][rows] / limit
        shares = shares[np.isfinite(shares)]
        square, count = square + float(np.sum(np.square(shares))), count + shares.size
    return square, count


def _finite(*columns: np.ndarray) -> tuple[np.ndarray, ...]:
    """``columns`` at the rows where the last one is finite (the columns themselves when it is everywhere)."""
    good = np.isfinite(columns[-1])
    if good.all():
        return columns
    return tuple(column[good] for column in columns)


def _last_miss(flags: np.ndarray) -> int | None:
    """The index of the last False entry of ``flags``, None if there is none."""
    if flags.all():
        return None
    return flags.size - 1 - int(np.argmin(flags[::-1]))


def _from_time(t: np.ndarray, start: float) -> int:
    """The first index with t >= start (t in time order: ``t >= start`` holds from there on)."""
    return int(np.searchsorted(t, start, side="left"))


def saturated_fraction(log: TickLog, mask: np.ndarray, max_force: np.ndarray) -> float | None:
    """The fraction of the ticks in ``mask`` in which any |f_<thruster>_cmd| exceeds its max_force."""
    max_force = _checked_max_force(max_force)
    if not np.any(mask):
        return None
    return float(np.mean(_clamped(log, mask, max_force)))


class _Moments:
    """Count, sum of squares and largest absolute value of the samples added since the last reset."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.count, self.square, self.peak = 0, 0.0, 0.0

    def add(self, values: np.ndarray) -> None:
        if values.size:
            self.count += values.size
            self.square += float(np.sum(np.square(values)))
            self.peak = max(self.peak, float(np.max(values)), -float(np.min(values)))

    @property
    def rms(self) -> float | None:
        return _number(math.sqrt(self.square / self.count)) if self.count else None

    @property
    def max_abs(self) -> float | None:
        return _number(self.peak) if self.count else None


class _Settle:
    """The time of the first sample from which a condition holds to the end (None if the last sample
    misses it, or there is none): the sample after the last miss, kept as the candidate across chunks."""

    def __init__(self) -> None:
        self.time: float | None = None  # None: no sample yet, or the last one missed

    def add(self, t: np.ndarray, flags: np.ndarray, miss: int | None = None) -> None:
        """``miss``: _last_miss(flags), if the caller has it."""
        if flags.size == 0:
            return
        miss = _last_miss(flags) if miss is None else miss
        if miss is not None:
            self.time = None if miss + 1 == flags.size else float(t[miss + 1])
        elif self.time is None:
            self.time = float(t[0])


class _First:
    """The time of the first flagged sample."""

    def __init__(self) -> None:
        self.time: float | None = None

    def add(self, t: np.ndarray, flags: np.ndarray) -> None:
        if self.time is None and flags.size:
            hits = np.flatnonzero(flags)
            if hits.size:
                self.time = float(t[hits[0]])


class _Largest:
    """The sample count and the largest ``keep`` samples added (all of them when ``keep`` is None), enough
    for an exact upper percentile.

    The 95th percentile (linear) of n samples interpolates between the sorted samples floor(0.95 (n-1))
    and the next, that is among the largest n - floor(0.95 (n-1)) <= 0.05 n + 2 samples: with n bounded by
    the leg's rows, keeping the largest ceil(0.05 max_rows) + 2 is exact. A sample not above the smallest
    of a full buffer is dropped at once; the buffer is cut back to ``keep`` when it holds twice as many.
    """

    def __init__(self, keep: int | None) -> None:
        self.keep, self.count, self.parts, self.size, self.floor = keep, 0, [], 0, -math.inf

    @classmethod
    def for_rows(cls, max_rows: int | None) -> _Largest:
        """Enough for the 95th percentile of at most ``max_rows`` samples (all of them if None)."""
        return cls(None if max_rows is None else (int(max_rows) + 19) // 20 + 2)

    def add(self, values: np.ndarray) -> None:
        self.count += values.size
        if self.keep is not None:
            values = values[values > self.floor]
        if values.size:
            self.parts.append(np.array(values, dtype=float))
            self.size += values.size
            if self.keep is not None and self.size > 2 * self.keep:
                self._cut()

    def _cut(self) -> np.ndarray:
        kept = np.concatenate(self.parts) if self.parts else np.zeros(0)
        if self.keep is not None and kept.size > self.keep:
            kept = np.partition(kept, kept.size - self.keep)[kept.size - self.keep:]
            self.floor = float(np.min(kept))
        self.parts, self.size = [kept], kept.size
        return kept

    def percentile(self, q: float) -> float | None:
        """np.percentile(all samples, q) (linear), from the largest samples kept."""
        n = self.count
        if n == 0:
            return None
        top = np.sort(self._cut())
        virtual = (n - 1) * np.true_divide(q, 100)  # numpy's "linear" virtual index, as numpy computes it
        below = n - top.size  # samples dropped, all below the ones kept
        if virtual >= n - 1:
            previous = following = n - 1
        else:
            previous = int(np.floor(virtual))
            following = previous + 1
        if previous < below:
            raise ValueError(f"hold_p95 of {n} samples needs more than the {top.size} largest kept: the leg had "
                             f"more rows than max_rows")
        a, b = top[previous - below], top[following - below]
        gamma = virtual - previous
        return _number(b - (b - a) * (1 - gamma) if gamma >= 0.5 else a + (b - a) * gamma)


def _unwrap_corrections(p: np.ndarray) -> np.ndarray:
    """The corrections np.unwrap adds to p[1:] step by step (period 2 pi), before their running sum."""
    dd = np.diff(p)
    period = 2.0 * np.pi
    high = period / 2
    ddmod = np.mod(dd + high, period) - high
    np.copyto(ddmod, high, where=(ddmod == -high) & (dd > 0))
    correction = ddmod - dd
    np.copyto(correction, 0, where=np.abs(dd) < high)
    return correction


class _Laps:
    """Revolutions about a centre from the unwrapped bearing of the samples added, as np.unwrap does it on
    the whole track: the first bearing, the last one and the running sum of the corrections."""

    def __init__(self, center: Sequence[float], direction: str) -> None:
        self.center, self.direction = (float(center[0]), float(center[1])), direction
        self.count, self.first, self.last, self.correction = 0, 0.0, 0.0, 0.0

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        good = np.isfinite(x) & np.isfinite(y)
        bearing = np.arctan2(x[good] - self.center[0], y[good] - self.center[1])  # from east towards north
        if bearing.size == 0:
            return
        if self.count == 0:
            self.first = bearing[0]
        steps = np.concatenate(([self.last], bearing)) if self.count else bearing
        corrections = _unwrap_corrections(steps)
        if corrections.size:  # the running sum continued as one cumsum over the whole track adds it
            self.correction = np.cumsum(np.concatenate(([self.correction], corrections)))[-1]
        self.count += bearing.size
        self.last = bearing[-1]

    @property
    def laps(self) -> float | None:
        if self.count < 2:
            return None
        turns = (self.last + self.correction - self.first) / (2.0 * np.pi)
        return _number(turns if self.direction != "cw" else -turns)


def circle_laps(x: np.ndarray, y: np.ndarray, center: Sequence[float], direction: str) -> float | None:
    """Revolutions about ``center`` from the first to the last sample, positive in ``direction``.

    The bearing of the vehicle from the centre is taken on a north-up map (east right), where "ccw"
    is counter-clockwise, and unwrapped sample by sample. None with fewer than two samples.
    """
    laps = _Laps(center, direction)
    laps.add(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return laps.laps


class _Coverage:
    """The fraction of the survey rectangle of ``geometry`` (corner ``origin``, unit vectors ``along`` and
    ``across``, sizes ``length`` and ``width``) within ``swath / 2`` of the track (x, y), sampled at the
    centres of a grid of about ``step`` metres (one line of samples for a rectangle of no width), marked
    chunk by chunk: each track sample marks the grid centres within swath / 2 of it.

    The track is thinned to every ``stride``-th finite sample, the stride fixed from the median spacing of
    the first ``COVERAGE_STRIDE_SAMPLES`` samples or more (those of the first chunks that hold them,
    kept until then; the whole leg when it is shorter) and its phase carried across chunks: samples about
    step / 4 apart, so a centre is judged to within step / 8.
    """

    def __init__(self, geometry: Mapping, step: float = COVERAGE_STEP) -> None:
        self.length, self.width = float(geometry["length"]), float(geometry["width"])
        self.radius = 0.5 * float(geometry["swath"])
        (self.x0, self.y0), self.along, self.across = geometry["origin"], geometry["along"], geometry["across"]
        self.step = step
        self.counts = (max(1, int(math.ceil(self.length / step))), max(1, int(math.ceil(self.width / step))))
        self.steps = (self.length / self.counts[0], self.width / self.counts[1])
        reach = [int(math.ceil(self.radius / size)) + 1 if size > 0 else 0 for size in self.steps]
        self.offsets = np.stack(np.meshgrid(np.arange(-reach[0], reach[0] + 1), np.arange(-reach[1], reach[1] + 1),
                                            indexing="ij"), axis=-1).reshape(-1, 2)
        self.covered: np.ndarray | None = None
        self.stride: int | None = None
        self.pending: list[tuple[np.ndarray, np.ndarray]] = []
        self.pending_size = 0
        self.index = 0  # finite samples marked or dropped by the thinning so far

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        good = np.isfinite(x) & np.isfinite(y)
        x, y = x[good], y[good]
        (ax, ay), (cx, cy) = self.along, self.across
        a, c = (x - self.x0) * ax + (y - self.y0) * ay, (x - self.x0) * cx + (y - self.y0) * cy
        if self.stride is not None:
            self._mark(a, c)
            return
        if a.size:
            self.pending.append((a, c))
            self.pending_size += a.size
        if self.pending_size >= COVERAGE_STRIDE_SAMPLES:
            self._settle_stride()

    def _settle_stride(self) -> None:
        a = np.concatenate([part[0] for part in self.pending])
        c = np.concatenate([part[1] for part in self.pending])
        spacing = np.hypot(np.diff(a), np.diff(c))
        median = np.median(spacing) if spacing.size else 0.0
        self.stride = max(1, int(0.25 * self.step / median)) if spacing.size and median > 0 else 1
        self.pending, self.pending_size = [], 0
        self._mark(a, c)

    def _mark(self, a: np.ndarray, c: np.ndarray) -> None:
        if self.covered is None:
            self.covered = np.zeros(self.counts, dtype=bool)
        first = (-self.index) % self.stride
        self.index += a.size
        a, c = a[first::self.stride], c[first::self.stride]
        steps, counts, offsets = self.steps, self.counts, self.offsets
        for block in range(0, a.size, 2048):
            pa, pc = a[block:block + 2048, None], c[block:block + 2048, None]
            i = np.floor(pa / steps[0]).astype(int) + offsets[None, :, 0]
            j = (np.floor(pc / steps[1]).astype(int) if steps[1] > 0 else np.zeros_like(pc, dtype=int))
            j = j + offsets[None, :, 1]
            inside = (i >= 0) & (i < counts[0]) & (j >= 0) & (j < counts[1])
            near = np.hypot((i + 0.5) * steps[0] - pa, (j + 0.5) * steps[1] - pc) <= self.radius
            hit = inside & near
            self.covered[i[hit], j[hit]] = True

    @property
    def value(self) -> float | None:
        if self.stride is None and self.pending_size:
            self._settle_stride()
        return None if self.covered is None else float(np.mean(self.covered))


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


class _Converged:
    """The time of the first sample within CONVERGENCE_DISTANCE of a path, and the moments of |error| over
    the samples from it on (NaN samples left out)."""

    def __init__(self) -> None:
        self.time: float | None = None

    def add(self, t: np.ndarray, error: np.ndarray, moments: _Moments, ready: np.ndarray | None = None) -> np.ndarray:
        """Add the samples (t, error) to ``moments`` from the first converged one on (and, with ``ready``,
        the first where ``ready`` holds too); returns the |error| added. ``ready`` requires finite errors."""
        t, error = _finite(t, error)
        distance = np.abs(error)
        if self.time is None:
            near = distance <= CONVERGENCE_DISTANCE
            hits = np.flatnonzero(near if ready is None else near & ready)
            if hits.size == 0:
                return distance[:0]
            self.time = float(t[hits[0]])
            distance = distance[hits[0]:]
        moments.add(distance)
        return distance


class _Swing:
    """The first swing of a signed excursion o beyond a line (o > 0 on the far side): from the first sample
    with o > 0 to the last one before o <= 0 again (or the last sample), its largest o; 0.0 if o never
    got above 0."""

    def __init__(self) -> None:
        self.crossed, self.done, self.peak = False, False, 0.0

    def add(self, beyond: np.ndarray) -> None:
        if self.done or beyond.size == 0:
            return
        if not self.crossed:
            hits = np.flatnonzero(beyond > 0.0)
            if hits.size == 0:
                return
            self.crossed, beyond = True, beyond[hits[0]:]
        back = np.flatnonzero(beyond <= 0.0)
        if back.size:
            self.done, beyond = True, beyond[:back[0]]
        if beyond.size:
            self.peak = max(self.peak, float(np.max(beyond)))


class _Segments:
    """The path figures of a waypoints or rows leg, straight by straight, on the true track (x, y).

    The path p0 -> p1 -> ... has the segments k = p_k -> p_(k+1); its straights are all of them (waypoints)
    or the rows (``geometry["row_segments"]``; the segments between are the chords of the turns). A tick
    belongs to one segment, in the order flown: the leg starts on segment 0 and passes to segment k + 1 at the
    first tick at which the vehicle is past the bisector of the corner at p_(k+1), (p - p_(k+1)).(c_k +
    c_(k+1)) >= 0 (c: unit directions). On each straight, e is the signed distance to its line (positive to
    its right), the figures those of a line leg over its ticks, from the first one within
    CONVERGENCE_DISTANCE at or past its start point's normal (the approach to the path before p0 is not the
    first straight's). The turn between straight j and straight j + 1 runs from the first tick after
    straight j's ticks to the first tick of straight j + 1 that counts in its figures (``turn_time``); its
    overshoot is the first swing (``_Swing``) of the excursion beyond straight j + 1's line on the outside
    of the turn, from the turn's start to the end of straight j + 1's ticks (``turn_overshoot``, 0.0
    without one, None if the leg ended before straight j + 1).
    """

    def __init__(self, geometry: Mapping) -> None:
        points = np.asarray(geometry["points"], dtype=float)
        self.start = points[:-1]
        steps = points[1:] - points[:-1]
        self.direction = steps / np.hypot(steps[:, 0], steps[:, 1])[:, None]
        self.bisector = self.direction[:-1] + self.direction[1:]  # at point k + 1, between segments k and k + 1
        self.straights = [int(k) for k in geometry.get("row_segments", range(len(self.start)))]
        self.straight_of = {segment: j for j, segment in enumerate(self.straights)}
        # the chords of the turn after straight j (the segments between it and straight j + 1)
        self.turn_of = {segment: j for j, (a, b) in enumerate(zip(self.straights[:-1], self.straights[1:]))
                        for segment in range(a + 1, b)}
        c = self.direction
        angles = np.arctan2(c[:-1, 0] * c[1:, 1] - c[:-1, 1] * c[1:, 0], np.sum(c[:-1] * c[1:], axis=1))
        # the turn from straight j to j + 1: positive to the right (its inside is then the right of the line)
        self.sense = [float(np.sign(np.sum(angles[a:b]))) for a, b in zip(self.straights[:-1], self.straights[1:])]
        count = len(self.straights)
        self.segment = 0
        self.converged = [_Converged() for _ in range(count)]
        self.moments = [_Moments() for _ in range(count)]
        self.leg = _Moments()
        self.turn_start: list[float | None] = [None] * max(0, count - 1)
        self.swings = [_Swing() for _ in range(count - 1)]

    def _error(self, segment: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        (x1, y1), (cx, cy) = self.start[segment], self.direction[segment]
        return -(x - x1) * cy + (y - y1) * cx

    def _along(self, segment: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        (x1, y1), (cx, cy) = self.start[segment], self.direction[segment]
        return (x - x1) * cx + (y - y1) * cy

    def add(self, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        good = np.isfinite(x) & np.isfinite(y)
        if not good.all():
            t, x, y = t[good], x[good], y[good]
        begin, last = 0, len(self.start) - 1
        while begin < t.size:
            segment = self.segment
            end = self._first_past(segment, x, y, begin) if segment < last else t.size
            self._add_segment(segment, t[begin:end], x[begin:end], y[begin:end])
            if end < t.size:
                self.segment += 1
                after = self.straight_of.get(segment)
                if after is not None and after < len(self.turn_start):
                    self.turn_start[after] = float(t[end])
            begin = end

    def _first_past(self, segment: int, x: np.ndarray, y: np.ndarray, begin: int) -> int:
        """The first index from ``begin`` at which (x, y) is past the bisector at the end of ``segment`` (x.size
        if none is), looked for in windows that double from FIRST_WINDOW: a segment costs about its own ticks,
        not every tick left in the chunk (which made a leg of many segments quadratic)."""
        (px, py), (bx, by) = self.start[segment + 1], self.bisector[segment]
        window = FIRST_WINDOW
        while begin < x.size:
            stop = min(begin + window, x.size)
            passed = np.flatnonzero((x[begin:stop] - px) * bx + (y[begin:stop] - py) * by >= 0.0)
            if passed.size:
                return begin + int(passed[0])
            begin, window = stop, 2 * window
        return x.size

    def _add_segment(self, segment: int, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        if t.size == 0:
            return
        straight = self.straight_of.get(segment)
        turn = straight - 1 if straight is not None else self.turn_of.get(segment)
        if turn is not None and turn >= 0:  # the excursion beyond the next straight's line, outside the turn
            following = self.straights[turn + 1]
            self.swings[turn].add(-self.sense[turn] * self._error(following, x, y))
        if straight is not None:
            ready = self._along(segment, x, y) >= 0.0  # a straight begins at its start point
            self.leg.add(self.converged[straight].add(t, self._error(segment, x, y), self.moments[straight], ready))

    def figures(self, start: float) -> tuple[dict, list]:
        """The leg's path figures over its straights, and the per-straight and per-turn ones (the values of
        the family's figures, in order)."""
        times = [converged.time for converged in self.converged]
        first = next((time for time in times if time is not None), None)
        leg = {"time_to_converge": _since(first, start), "cross_track_rms": self.leg.rms,
               "cross_track_max": self.leg.max_abs}
        reached = [self.segment >= straight for straight in self.straights[1:]]
        turn_times = [None if time is None or begin is None else _number(time - begin)
                      for time, begin in zip(times[1:], self.turn_start)]
        overshoots = [swing.peak if got else None for swing, got in zip(self.swings, reached)]
        known = [value for value in overshoots if value is not None]
        return leg, [[_since(time, start) for time in times], [moments.rms for moments in self.moments],
                     [moments.max_abs for moments in self.moments], turn_times, overshoots,
                     max(known) if known else None]


class _PathError:
    """The figures of a leg that depend on its path error (the logged one, or the true one: which of the
    two counts is known at the leg's end, from whether it was flown on estimates)."""

    def __init__(self, family: str, max_rows: int | None) -> None:
        self.family = family
        # path: from the first tick within CONVERGENCE_DISTANCE (self.converged); circle: from the first
        # proximity tick; goto (hold): from HOLD_SETTLING_TIME after it, with the largest distances for the p95
        self.converged, self.moments = _Converged(), _Moments()
        self.largest = _Largest.for_rows(max_rows) if family == "hold" else None

    def add(self, t: np.ndarray, error: np.ndarray, reached: int | None, hold_from: float | None) -> None:
        """``reached``: the first row of the chunk in proximity since the leg first reached it (None
        before); ``hold_from``: the time the hold window opens."""
        if self.family == "path":
            self.converged.add(t, error, self.moments)
        elif self.family == "circle" and reached is not None:
            self.moments.add(_finite(error[reached:])[0])
        elif self.family == "hold" and hold_from is not None:
            hold = _finite(error[_from_time(t, hold_from):])[0]
            self.moments.add(hold)
            self.largest.add(hold)

    def figures(self, start: float) -> dict:
        if self.family == "path":
            return {"time_to_converge": _since(self.converged.time, start),
                    "cross_track_rms": self.moments.rms, "cross_track_max": self.moments.max_abs}
        if self.family == "circle":
            return {"radial_rms": self.moments.rms, "radial_max": self.moments.max_abs}
        return {"hold_rms": self.moments.rms, "hold_p95": self.largest.percentile(95.0),
                "hold_max": self.moments.max_abs}


class _Navigation:
    """Estimator and positioning figures of a leg: the true estimation error, how often it lies within the
    filter's own 95 % region, and the fixes.

    The error is e = (x_est - x, y_est - y), its size |e| (``estimation_error_rms``, ``estimation_error_max``).
    ``estimation_error_within_own_95_fraction`` is the fraction of the ticks with a finite error and sigmas
    at which (e_x / sigma_x)^2 + (e_y / sigma_y)^2 <= CHI2_2DOF_95 (the log has no cross-covariance: the
    region is the ellipse of the axes' variances; a zero sigma holds only a zero error).
    ``fixes_accepted_fraction`` is over the fixes received (accepted, rejected, or resetting the filter
    after too many rejections: ``estimator_resets``); lost fixes are counted apart.
    ``outliers_rejected_fraction`` is over the wild fixes received, and ``good_fixes_rejected_fraction``
    over the others.
    """

    def __init__(self) -> None:
        self.error = _Moments()
        self.judged, self.within = 0, 0  # ticks with a finite error and sigmas; those inside the 95 % region
        self.labels: tuple[str, ...] = ()
        self.pairs = np.zeros(0, dtype=np.intp)  # rows per (status code k, outlier o), at 2 k + o

    def add(self, log: TickLog, rows: slice, x: np.ndarray, y: np.ndarray, x_est: np.ndarray | None) -> None:
        """``x``, ``y``, ``x_est``: the chunk's columns of ``log[rows]``; x_est None when it has no finite
        entry (the error has none then)."""
        if x_est is not None:
            ex, ey = x_est - x, log["y_est"][rows] - y
            self.error.add(_finite(np.hypot(ex, ey))[0])
            self._add_within(ex, ey, log["sigma_x"][rows], log["sigma_y"][rows])
        self.labels = log.categories.get("fix_status", ())
        pairs = np.bincount((2.0 * log["fix_status"][rows] + (log["fix_outlier"][rows] == 1.0)).astype(np.intp),
                            minlength=2 * len(self.labels))[:2 * len(self.labels)]
        self.pairs = pairs if self.pairs.size == 0 else self.pairs + pairs

    def _add_within(self, ex: np.ndarray, ey: np.ndarray, sigma_x: np.ndarray, sigma_y: np.ndarray) -> None:
        good = np.isfinite(ex) & np.isfinite(ey) & np.isfinite(sigma_x) & np.isfinite(sigma_y)
        if not good.all():
            ex, ey, sigma_x, sigma_y = ex[good], ey[good], sigma_x[good], sigma_y[good]
        with np.errstate(divide="ignore", invalid="ignore"):  # e / 0 is inf (outside), 0 / 0 is taken as 0
            ratio_x = np.where(ex == 0.0, 0.0, ex / sigma_x)
            ratio_y = np.where(ey == 0.0, 0.0, ey / sigma_y)
        self.judged += ex.size
        self.within += int(np.count_nonzero(ratio_x * ratio_x + ratio_y * ratio_y <= CHI2_2DOF_95))

    def _count(self, statuses: tuple[str, ...], outlier: tuple[int, ...] = (0, 1)) -> int:
        return sum(int(self.pairs[2 * self.labels.index(label) + o])
                   for label in statuses if label in self.labels for o in outlier)

    def figures(self) -> dict:
        received = ("accepted", "rejected", "reset")
        outliers, good = self._count(received, (1,)), self._count(received, (0,))
        return {
            "estimation_error_rms": self.error.rms,
            "estimation_error_max": self.error.max_abs,
            "estimation_error_within_own_95_fraction": _fraction(self.within, self.judged),
            "fixes_received": outliers + good,
            "fixes_lost": self._count(("lost",)),
            "estimator_resets": self._count(("reset",)),
            "fixes_accepted_fraction": _fraction(self._count(("accepted",)), outliers + good),
            "outliers_received": outliers,
            "outliers_rejected_fraction": _fraction(self._count(("rejected",), (1,)), outliers),
            "good_fixes_rejected_fraction": _fraction(self._count(("rejected",), (0,)), good),
        }


def range_columns(ranges) -> tuple[np.ndarray, np.ndarray]:
    """``(t_emit, status)`` of the run's table of acoustic ranges (one row per range interrogated: a pandas
    DataFrame, or a mapping of columns, with at least ``t_emit`` (s) and ``status``, one of RANGE_STATUSES),
    checked: ValueError for a missing column, a non-finite ``t_emit`` or an unknown status, naming the row."""
    for column in ("t_emit", "status"):
        if column not in ranges:
            raise ValueError(f"the ranges table has no column {column!r}: it needs t_emit (s) and status")
    t_emit = np.asarray(ranges["t_emit"], dtype=float)
    status = np.asarray(ranges["status"], dtype=object).astype(str)
    bad = np.flatnonzero(~np.isfinite(t_emit))
    if bad.size:
        raise ValueError(f"ranges row {int(bad[0])}: t_emit = {float(t_emit[bad[0]])!r}: must be finite (s)")
    unknown = np.flatnonzero(~np.isin(status, RANGE_STATUSES))
    if unknown.size:
        raise ValueError(f"ranges row {int(unknown[0])}: status = {str(status[unknown[0]])!r}: must be one of "
                         f"{', '.join(RANGE_STATUSES)}")
    return t_emit, status


def range_figures(columns: tuple[np.ndarray, np.ndarray], start: float, end: float, *, closed: bool = False) -> dict:
    """``ranges_received``, ``ranges_rejected``, ``ranges_lost`` of the ranges of ``columns`` (range_columns)
    whose ``t_emit`` is in [start, end), or [start, end] when ``closed`` (the run's last leg). Received:
    RANGES_RECEIVED (a reply arrived, whatever the filter did with it); rejected: ``"rejected"``; lost:
    RANGES_LOST (no reply, or the beacon beyond range); a reply still travelling at the end is neither."""
    t_emit, status = columns
    inside = (t_emit >= start) & ((t_emit <= end) if closed else (t_emit < end))
    status = status[inside]
    lost = int(np.count_nonzero(np.isin(status, RANGES_LOST)))
    return {"ranges_received": int(np.count_nonzero(np.isin(status, RANGES_RECEIVED))),
            "ranges_rejected": int(np.count_nonzero(status == "rejected")),
            "ranges_lost": lost}


def _fraction(part: int, whole: int) -> float | None:
    return float(part) / whole if whole else None


#: The path figure family of each horizontal mode family (maresim.control.mode.FIGURES).
_PATH_FAMILIES = ("path", "circle", "hold")
#: The families of the figures per straight and per turn of a path of segments (waypoints, rows).
_SEGMENT_FAMILIES = ("segments", "rows")


class _LegFigures:
    """The running figures of one leg (see LegFiguresAccumulator)."""

    def __init__(self, leg: LegInfo, max_force: np.ndarray, max_rows: int | None) -> None:
        self.leg, self.max_force = leg, max_force
        families = (*VERTICAL_BY_NAME[leg.vertical_mode].metrics, *HORIZONTAL_BY_NAME[leg.horizontal_mode].metrics)
        self.depth, self.pitch = "depth" in families, "pitch" in families
        self.path = next((family for family in families if family in _PATH_FAMILIES), None)
        self.rows, self.clamped, self.start = 0, 0, math.nan
        self.effort_square, self.effort_terms = 0.0, 0
        self.estimated = False
        self.navigation = _Navigation()
        if self.depth:
            self.depth_error, self.depth_first, self.depth_settle = _Moments(), _First(), _Settle()
            self.overshoot_count, self.first_error, self.first_z = 0, 0.0, [0.0, 0.0]
            self.highest, self.lowest = -math.inf, math.inf  # of e
        if self.pitch:
            self.pitch_error = _Moments()
        geometry = leg.geometry
        if self.path is not None:
            self.proximity, self.proximity_rows, self.reached_rows = _First(), 0, 0
            self.target = geometry.get("target") if self.path == "hold" else None
            self.center = geometry.get("center") if self.path == "circle" else None
            self.laps = _Laps(self.center, geometry.get("direction", "ccw")) if self.center is not None else None
            self.logged = _PathError(self.path, max_rows)
            self.truth = _PathError(self.path, max_rows) if self._judged_on_truth() else None
        self.straights = next((family for family in families if family in _SEGMENT_FAMILIES), None)
        self.segments = (_Segments(geometry) if self.straights is not None and "points" in geometry else None)
        self.coverage = (_Coverage(geometry) if "survey" in families and "swath" in geometry else None)
        self.survey = "survey" in families

    def _judged_on_truth(self) -> bool:
        """Whether leg_path_error gives the true path error (else the logged one), and it matters."""
        if self.target is not None:  # the holding distance is from the target, not the path error
            return False
        return leg_path_error(np.zeros(1), np.zeros(1), self.leg, None) is not None  # None: falls back

    def add(self, log: TickLog, rows: slice) -> None:
        t = log.t[rows]
        if self.rows == 0:
            self.start = float(t[0])
        self.rows += t.size
        self.clamped += int(np.count_nonzero(_clamped(log, rows, self.max_force)))
        square, terms = _effort_square(log, rows, self.max_force)
        self.effort_square, self.effort_terms = self.effort_square + square, self.effort_terms + terms
        x, y, x_est = log["x"][rows], log["y"][rows], log["x_est"][rows]
        estimated = bool(np.isfinite(x_est).any())
        self.estimated = self.estimated or estimated
        self.navigation.add(log, rows, x, y, x_est if estimated else None)
        settled = _from_time(t, self.start + SETTLING_TIME)
        if self.depth:
            self._add_depth(t, log["z"][rows], log["z_ref"][rows])
        if self.pitch:
            error = wrap_angles(log["theta"][rows][settled:] - log["theta_ref"][rows][settled:])
            self.pitch_error.add(_finite(error)[0])
        if self.path is not None:
            self._add_path(log, rows, t, x, y)
        if self.coverage is not None:
            self.coverage.add(x, y)

    def _add_depth(self, t: np.ndarray, z: np.ndarray, z_ref: np.ndarray) -> None:
        t_good, z_good, error = _finite(t, z, z - z_ref)
        self.depth_error.add(error[_from_time(t_good, self.start + SETTLING_TIME):])
        within = np.abs(error) <= DEPTH_TOLERANCE
        self.depth_first.add(t_good, within)
        self.depth_settle.add(t_good, within)
        if z_good.size:  # the overshoot counts the samples where z - z_ref is finite, as the rest do
            if self.overshoot_count == 0:
                self.first_error = float(error[0])
            for k in range(self.overshoot_count, min(2, self.overshoot_count + z_good.size)):
                self.first_z[k] = float(z_good[k - self.overshoot_count])
            self.overshoot_count += z_good.size
            self.highest = max(self.highest, float(np.max(error)))
            self.lowest = min(self.lowest, float(np.min(error)))

    def _add_path(self, log: TickLog, rows: slice, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        proximity = log["guidance_phase"][rows] == _code(log, "guidance_phase", "proximity", GUIDANCE_PHASES)
        before = self.proximity.time is None
        self.proximity.add(t, proximity)
        self.proximity_rows += int(np.count_nonzero(proximity))
        reached = None
        if self.proximity.time is not None:
            reached = int(np.argmax(proximity)) if before else 0
            self.reached_rows += t.size - reached
        hold_from = self.proximity.time + HOLD_SETTLING_TIME if self.proximity.time is not None else None
        if self.laps is not None and reached is not None:
            self.laps.add(x[reached:], y[reached:])
        if self.target is not None:
            logged = np.hypot(x - float(self.target[0]), y - float(self.target[1]))
        else:
            logged = log["cross_track"][rows]
            if self.path == "hold":
                logged = np.abs(logged)
        if self.segments is not None:  # judged straight by straight on the true track
            self.segments.add(t, x, y)
            return
        if self.truth is not None:
            truth = leg_path_error(x, y, self.leg, logged)
            self.truth.add(t, np.abs(truth) if self.path == "hold" else truth, reached, hold_from)
        if self.truth is None or not self.estimated:  # else only the true error counts
            self.logged.add(t, logged, reached, hold_from)

    def figures(self, leg: LegInfo, ranges: tuple[np.ndarray, np.ndarray] | None = None,
                closed: bool = False) -> dict:
        """The leg's figures; with ``ranges`` (the run's range_columns) its range_figures (``closed``: the
        run's last leg, whose end time counts)."""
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
            "ticks": self.rows,
            "saturated_fraction": self.clamped / self.rows if self.rows else None,
            "thrust_effort": math.sqrt(self.effort_square / self.effort_terms) if self.effort_terms else None,
        }
        if self.depth:
            figures.update({
                "depth_rms": self.depth_error.rms,
                "depth_max_abs": self.depth_error.max_abs,
                "depth_overshoot": self._overshoot(),
                "time_to_depth": _since(self.depth_first.time, start),
                "time_to_depth_settled": _since(self.depth_settle.time, start),
            })
        if self.pitch:
            rms, worst = self.pitch_error.rms, self.pitch_error.max_abs
            figures.update({
                "pitch_rms": rms,
                "pitch_max_abs": worst,
                "pitch_rms_deg": None if rms is None else math.degrees(rms),
                "pitch_max_abs_deg": None if worst is None else math.degrees(worst),
            })
        if self.path is not None:
            figures.update(self._path_figures(start))
        if self.straights is not None:
            values = self.segments.figures(start)[1] if self.segments is not None else [None] * 6
            figures.update(zip(FIGURES[self.straights], values, strict=True))
        if self.survey:
            figures.update({"coverage": None, "swath": None, "points": None} if "swath" not in leg.geometry else
                           {"coverage": self.coverage.value if self.coverage is not None else None,
                            "swath": float(leg.geometry["swath"]),
                            "points": [list(point) for point in leg.geometry["points"]]})
        if self.estimated:
            figures.update(self.navigation.figures())
        if ranges is not None:
            figures.update(range_figures(ranges, start, float(leg.end_time), closed=closed))
        return figures

    def _overshoot(self) -> float | None:
        """The largest excursion beyond z_ref on the far side from where the leg started (m), 0.0 if none.

        The side the leg started on is that of its first sample with a reference: above the reference if z
        was shallower by more than ``DEPTH_TOLERANCE`` (the far side is then deeper), below it if deeper by
        more. A leg that starts within the tolerance (a depth leg taking over from a dive that ended on
        reaching the depth) is arriving: its far side is the one it was moving towards, from the first two
        samples. A leg that starts within the tolerance at rest has no far side and every excursion counts.
        None when there is no sample.
        """
        if self.overshoot_count == 0:
            return None
        if self.first_error < -DEPTH_TOLERANCE:
            side = 1.0
        elif self.first_error > DEPTH_TOLERANCE:
            side = -1.0
        else:
            side = float(np.sign(self.first_z[1] - self.first_z[0])) if self.overshoot_count > 1 else 0.0
        beyond = {1.0: self.highest, -1.0: -self.lowest}.get(side, max(self.highest, -self.lowest))
        return _number(max(0.0, beyond))

    def _path_figures(self, start: float) -> dict:
        error = self.truth if self.truth is not None and self.estimated else self.logged
        reached = self.proximity.time
        shared = {"time_to_proximity": _since(reached, start)}
        if self.path == "path":
            shared["proximity_fraction"] = self.proximity_rows / self.rows if self.rows else None
            own = self.segments.figures(start)[0] if self.segments is not None else error.figures(start)
            return {**own, **shared}
        if self.path == "circle":
            if reached is None:
                return {"time_to_proximity": None, "radial_rms": None, "radial_max": None,
                        "proximity_fraction": None, "laps": None}
            return {**shared, **error.figures(start), "proximity_fraction": self.proximity_rows / self.reached_rows,
                    "laps": self.laps.laps if self.laps is not None else None}
        return {**shared, **error.figures(start)}


class LegFiguresAccumulator:
    """The figures of every leg of a mission (``leg_metrics``), accumulated from its tick log fed chunk by
    chunk in time order (``add``), with memory independent of the mission's length.

    ``legs`` are the mission's legs with their static fields (index, name, modes, geometry, until); their
    times may be unknown yet. Chunks are consecutive TickLogs with the same columns and categories, ``t``
    non-decreasing across them; a chunk boundary may fall anywhere (inside a leg, at a leg change).
    ``max_rows`` bounds the rows of any leg (the run's ticks): with it the buffer of ``hold_p95`` keeps the
    ceil(0.05 max_rows) + 2 largest holding distances of a goto leg, which is exact (see ``_Largest``);
    without it, every holding distance is kept (exact, not bounded).
    Rows whose ``leg`` value is not one of ``legs`` are ignored.
    """

    def __init__(self, legs: Sequence[LegInfo], max_force: np.ndarray, max_rows: int | None = None) -> None:
        max_force = _checked_max_force(max_force)
        self._legs = {int(leg.index): _LegFigures(leg, max_force, max_rows) for leg in legs}

    def add(self, chunk: TickLog) -> None:
        """Accumulate the next rows of the log (same columns and categories as the previous chunks)."""
        if len(chunk) == 0:
            return
        leg = chunk["leg"]
        changes = np.flatnonzero(leg[1:] != leg[:-1]) + 1
        bounds = np.concatenate(([0], changes, [leg.size]))
        for begin, end in zip(bounds[:-1], bounds[1:]):
            value = float(leg[begin])
            figures = self._legs.get(int(value)) if math.isfinite(value) and value == int(value) else None
            if figures is not None:
                figures.add(chunk, slice(int(begin), int(end)))

    def figures(self, legs_as_flown: Sequence[LegInfo], ranges=None) -> list[dict]:
        """The JSON-ready figures of each leg of ``legs_as_flown`` (with their real start and end times, in
        the order flown); with ``ranges``, the run's table of acoustic ranges (range_figures: a pandas
        DataFrame, one row per range interrogated), each leg's range counts too (the last leg's end time
        included in it)."""
        last = len(legs_as_flown) - 1
        columns = range_columns(ranges) if ranges is not None else None
        return [to_json_ready(self._for(leg).figures(leg, columns, closed=number == last))
                for number, leg in enumerate(legs_as_flown)]

    def _for(self, leg: LegInfo) -> _LegFigures:
        try:
            return self._legs[int(leg.index)]
        except KeyError:
            raise ValueError(f"leg {leg.index} ({leg.name}) is not one of the legs accumulated: "
                             f"{sorted(self._legs)}") from None


def leg_metrics(log: TickLog, leg: LegInfo, max_force: np.ndarray, ranges=None) -> dict:
    """The accuracy figures of one leg (see the module docstring for their definitions), JSON-ready; with
    ``ranges`` (range_figures), the ranges emitted from its start to its end (both included)."""
    accumulator = LegFiguresAccumulator([leg], max_force, max_rows=len(log))
    accumulator.add(log)
    return accumulator.figures([leg], ranges)[0]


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


def summary_document(leg_figures: Sequence[dict], legs: Sequence[LegInfo], extra: dict | None = None) -> dict:
    """``{"legs": leg_figures, "geometry": [each leg's LegInfo.geometry], **extra}``, ready for ``json.dump``;
    ``geometry`` (``{}`` for a leg without one) is what a report drawn from a run folder alone needs to draw
    the plan (maresim.report.mcap_export).

    ``extra`` (run-level facts: mission name, seed, wall time...) is made JSON-ready the same way; it may
    not have a key ``legs``.
    """
    extra = {} if extra is None else dict(extra)
    for key in ("legs", "geometry"):
        if key in extra:
            raise ValueError(f"extra summary entries must not have the key {key!r}: it holds the legs' "
                             f"{'figures' if key == 'legs' else 'geometry'}")
    return {"legs": list(leg_figures), "geometry": [to_json_ready(dict(leg.geometry)) for leg in legs],
            **to_json_ready(extra)}


def mission_summary(log: TickLog, legs: Sequence[LegInfo], max_force: np.ndarray,
                    extra: dict | None = None, ranges=None) -> dict:
    """The summary document (:func:`summary_document`) of the legs' figures (leg_metrics) computed on ``log``
    fed whole (and on the run's ``ranges`` table, if given: range_figures)."""
    accumulator = LegFiguresAccumulator(legs, max_force, max_rows=len(log))
    accumulator.add(log)
    return summary_document(accumulator.figures(legs, ranges), legs, extra)
