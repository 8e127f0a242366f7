"""What maresim knows of one position estimator, declared once in the estimator's own module.

An :class:`Estimator` is a filter of the horizontal position between acoustic fixes: its state and
covariance sizes and its compiled kernels, each with the fixed argument order below. The loop keeps
the estimator's state and covariance in its run vector (sized by the largest estimator of
:mod:`maresim.navigation.registry`), the latency history of them, and calls the kernels through the
registry's generated dispatch on the estimator's code; what is common to every estimator (the latency
replay of a late fix, the rejections in a row, the process model's velocity through the water, the
estimate's log columns) is :mod:`maresim.navigation.estimator`'s.

The kernels (``state`` a vector of ``state_size``, ``covariance`` a ``(covariance_size, covariance_size)``
matrix, ``tuning`` the TUNING vector, positions in metres north and east, velocities in m/s earth frame):

- ``initialise(state, covariance, x, y, tuning)``: at the start, at the position (x, y).
- ``predict(state, covariance, water_north, water_east, dt, tuning)``: one step of ``dt`` s with the
  velocity through the water of the process model.
- ``correct(state, covariance, fix, tuning)`` -> (status, normalised innovation): an acoustic fix of the
  position (``fix`` a FIX_MEASUREMENT vector: where, and its own error covariance), applied with the state at the
  fix's own time (the caller rewinds to it and replays the
  predictions after it); status FIX_ACCEPTED, FIX_REJECTED (the caller counts them in a row) or
  FIX_UNUSED (an estimator that takes no fixes).
- ``correct_current(state, covariance, current_x, current_y, tuning)``: a measurement of the current
  (a ground-referenced velocity sensor: ground velocity minus velocity through the water).
- ``reset(state, covariance, fix, tuning)``: re-initialise on a fix, after ``max_rejections`` rejections in
  a row.
- ``correct_range(state, covariance, measurement, tuning)`` -> (status, normalised innovation, predicted range):
  one acoustic range to a seabed beacon (``measurement`` a RANGE_MEASUREMENT vector), applied with the state at
  the reply's reception (the caller rewinds to it, as for a fix); status FIX_ACCEPTED, FIX_REJECTED (counted in a
  row as for fixes) or FIX_UNUSED (an estimator that takes no ranges: then the innovation is 0 and the predicted
  range NaN).
- ``reopen(state, covariance, tuning)``: after too many ranges rejected in a row (of one beacon), the position's
  uncertainty opened again: its variances increased by ``initial_sigma``^2 (about the initial uncertainty for a
  filter that was confident, wider for one reopened again), its correlations cleared, the estimate kept; the
  caller then offers the same range again (logged FIX_RESET if accepted). An estimator that takes no ranges
  does nothing.
- ``position(state)`` -> (x, y); ``current(state)`` -> (north, east) of the current it estimates;
  ``position_variance(covariance)`` -> (variance of x, variance of y).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..compiled import inline_kernel
from ..layout import Fields, Layout
from ..sensing.draws import FIX_UNUSED


class Tuning(Fields):
    """The estimator's tuning, one vector every kernel reads (maresim.flight.mission_run packs it from the
    mission's [positioning], [estimator] and [sensors.velocity]): the fix error (m, 1 sigma per axis), the gate
    and the rejections in a row before a reset, the process noise densities, the uncertainty at the start, the
    velocity sensor's error (m/s); for acoustic ranges (an estimator that takes them,
    :mod:`maresim.navigation.range_ekf`), the gate on the normalised innovation and its floor, of
    sqrt(RANGE_GATE_FLOOR^2 + (RANGE_GATE_SLOPE r)^2) m at the predicted range r (a floor on the innovation's
    standard deviation the gate is applied to, as DUNE's range-dependent rejection constants)."""

    FIX_SIGMA = 1
    GATE = 1
    MAX_REJECTIONS = 1
    POSITION_NOISE = 1
    CURRENT_NOISE = 1
    INITIAL_SIGMA = 1
    INITIAL_CURRENT_SIGMA = 1
    VELOCITY_SIGMA = 1
    RANGE_GATE = 1
    RANGE_GATE_FLOOR = 1
    RANGE_GATE_SLOPE = 1


TUNING = Layout.of("estimator tuning", Tuning)
TUNING_SIZE = TUNING.size
#: The range gate's tuning by default (the mission's [estimator] keys range_gate, range_gate_floor and
#: range_gate_slope take their defaults from here): 3 standard deviations (a good range is refused 27 times in
#: 10,000), floored at 0.2 % of the range (a 3 m/s error of the assumed sound speed) and no more: a floor of 1 m
#: let a reflected reply (3.3 m long) in while the filter converged: over 16 seeds of tests/test_lbl.py's line,
#: 7 ended above 1.2 times the clean error, one locked onto the mirror image of two beacons (400 m off).
RANGE_TUNING_DEFAULTS = {"RANGE_GATE": 3.0, "RANGE_GATE_FLOOR": 0.0, "RANGE_GATE_SLOPE": 0.002}


class RangeMeasurement(Fields):
    """One acoustic range to a seabed beacon as the estimator takes it (RANGE_MEASUREMENT), positions in metres
    north, east, down:

    - RANGE: the measured range, the assumed sound speed times (two-way travel time - turnaround) / 2;
    - BEACON: the beacon's position (x, y, z);
    - DEPTH, EMIT_DEPTH: the vehicle's depth, as measured, at the reply's reception and at the interrogation;
    - DISPLACEMENT: the estimate's own horizontal displacement from the interrogation to the reception (the loop,
      maresim.sim.ranging, gives its velocity over the ground, water velocity plus current, times the time
      between them), so that the range is predicted from the state at the reception alone;
    - SIGMA: the range's standard deviation (m).
    """

    RANGE = 1
    BEACON = 3
    DEPTH = 1
    EMIT_DEPTH = 1
    DISPLACEMENT = 2
    SIGMA = 1


RANGE_MEASUREMENT = Layout.of("range measurement", RangeMeasurement)
RANGE_MEASUREMENT_SIZE = RANGE_MEASUREMENT.size

class FixMeasurement(Fields):
    """One horizontal position fix as the estimator takes it (FIX_MEASUREMENT): where (x north, y east; m) and
    the covariance of its error (m^2): the fixes of [positioning] kind = "fix" have sigma^2 on both axes and no
    correlation; a USBL fix has the ellipse its transceiver's range and angle errors give at its range
    (maresim.sensing.usbl.fix_covariance)."""

    X = 1
    Y = 1
    VARIANCE_X = 1
    COVARIANCE_XY = 1
    VARIANCE_Y = 1


FIX_MEASUREMENT = Layout.of("fix measurement", FixMeasurement)
FIX_MEASUREMENT_SIZE = FIX_MEASUREMENT.size

#: What an estimator may take: the position fixes of [positioning] kind = "fix" and "usbl", the ranges of
#: kind = "lbl".
MEASUREMENT_KINDS = {"fix": "fixes", "lbl": "ranges", "usbl": "fixes"}

#: The kernels an estimator declares and their arguments (the module's docstring says what each means).
KERNELS = {
    "initialise": ("state", "covariance", "x", "y", "tuning"),
    "predict": ("state", "covariance", "water_north", "water_east", "dt", "tuning"),
    "correct": ("state", "covariance", "fix", "tuning"),
    "correct_current": ("state", "covariance", "current_x", "current_y", "tuning"),
    "reset": ("state", "covariance", "fix", "tuning"),
    "correct_range": ("state", "covariance", "measurement", "tuning"),
    "reopen": ("state", "covariance", "tuning"),
    "position": ("state",),
    "current": ("state",),
    "position_variance": ("covariance",),
}


@inline_kernel
def ignore_range(state, covariance, measurement, tuning):
    """``correct_range`` of an estimator that takes no ranges: FIX_UNUSED, no innovation, no predicted range."""
    return FIX_UNUSED, 0.0, np.nan


@inline_kernel
def nothing_to_reopen(state, covariance, tuning):
    """``reopen`` of an estimator that takes no ranges (never called: none is ever rejected)."""


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Estimator:
    """One estimator: its name in the mission file (``[estimator] kind``), the sizes of its state and of its
    (square) covariance, its kernels (see the module's docstring for their arguments), and the measurements it
    ``takes`` (MEASUREMENT_KINDS: a mission's positioning must give one of them, unless it takes none)."""

    name: str
    description: str  # one line, for the docs and the error naming the known estimators
    takes: tuple[str, ...]
    state_size: int
    covariance_size: int
    initialise: Any
    predict: Any
    correct: Any
    correct_current: Any
    reset: Any
    correct_range: Any
    reopen: Any
    position: Any
    current: Any
    position_variance: Any

    def __post_init__(self) -> None:
        unknown = sorted(set(self.takes) - set(MEASUREMENT_KINDS.values()))
        if unknown:
            raise ValueError(f"estimator {self.name}: it takes {unknown}, not among {sorted(MEASUREMENT_KINDS.values())}")
        if self.state_size < 2 or self.covariance_size < 2:
            raise ValueError(f"estimator {self.name}: its state and covariance hold at least the position (2); "
                             f"it declares {self.state_size} and {self.covariance_size}")
