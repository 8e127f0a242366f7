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
- ``correct(state, covariance, fix_x, fix_y, tuning)`` -> (status, normalised innovation): an acoustic fix
  of the position, applied with the state at the fix's own time (the caller rewinds to it and replays the
  predictions after it); status FIX_ACCEPTED, FIX_REJECTED (the caller counts them in a row) or
  FIX_UNUSED (an estimator that takes no fixes).
- ``correct_current(state, covariance, current_x, current_y, tuning)``: a measurement of the current
  (a ground-referenced velocity sensor: ground velocity minus velocity through the water).
- ``reset(state, covariance, fix_x, fix_y, tuning)``: re-initialise on a fix, after ``max_rejections``
  rejections in a row.
- ``position(state)`` -> (x, y); ``current(state)`` -> (north, east) of the current it estimates;
  ``position_variance(covariance)`` -> (variance of x, variance of y).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..layout import Fields, Layout


class Tuning(Fields):
    """The estimator's tuning, one vector every kernel reads (maresim.flight.mission_run packs it from the
    mission's [positioning], [estimator] and [sensors.velocity]): the fix error (m, 1 sigma per axis), the gate
    and the rejections in a row before a reset, the process noise densities, the uncertainty at the start, the
    velocity sensor's error (m/s)."""

    FIX_SIGMA = 1
    GATE = 1
    MAX_REJECTIONS = 1
    POSITION_NOISE = 1
    CURRENT_NOISE = 1
    INITIAL_SIGMA = 1
    INITIAL_CURRENT_SIGMA = 1
    VELOCITY_SIGMA = 1


TUNING = Layout.of("estimator tuning", Tuning)
TUNING_SIZE = TUNING.size

#: The kernels an estimator declares and their arguments (the module's docstring says what each means).
KERNELS = {
    "initialise": ("state", "covariance", "x", "y", "tuning"),
    "predict": ("state", "covariance", "water_north", "water_east", "dt", "tuning"),
    "correct": ("state", "covariance", "fix_x", "fix_y", "tuning"),
    "correct_current": ("state", "covariance", "current_x", "current_y", "tuning"),
    "reset": ("state", "covariance", "fix_x", "fix_y", "tuning"),
    "position": ("state",),
    "current": ("state",),
    "position_variance": ("covariance",),
}


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Estimator:
    """One estimator: its name in the mission file (``[estimator] kind``), the sizes of its state and of its
    (square) covariance, and its kernels (see the module's docstring for their arguments)."""

    name: str
    description: str  # one line, for the docs and the error naming the known estimators
    state_size: int
    covariance_size: int
    initialise: Any
    predict: Any
    correct: Any
    correct_current: Any
    reset: Any
    position: Any
    current: Any
    position_variance: Any

    def __post_init__(self) -> None:
        if self.state_size < 2 or self.covariance_size < 2:
            raise ValueError(f"estimator {self.name}: its state and covariance hold at least the position (2); "
                             f"it declares {self.state_size} and {self.covariance_size}")
