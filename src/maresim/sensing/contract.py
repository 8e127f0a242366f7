"""What maresim knows of one kind of sensor, declared once in the sensor's own module.

A :class:`SensorKind` is the mission file's record of the sensor, the size and units of one sample, the part of
the measured state it writes, how the loop takes its samples (its ``role``), and :meth:`SensorKind.configure`,
which turns a validated mission into the numbers of the sensor's row of the sensor table
(:mod:`maresim.sensing.table`), or None when the mission does not fly it. Its code is its position in
:mod:`maresim.sensing.registry`, and its random stream is named by its ``name``
(:data:`maresim.sensing.draws.STREAMS`).

The roles, that is the loop's three paths, each written once for every sensor of the role:

- READING: read on every control tick, the true value of its slots of the state plus the drawn error
  (:func:`maresim.sensing.instruments.measure`): depth, attitude, rates.
- POSITION_FIX: a horizontal position (x, y) valid at its sample's tick and applied by the estimator when it
  arrives, ``delay`` ticks later (the latency replay of :func:`maresim.navigation.estimator.apply_fixes`).
- VELOCITY: body velocity (u, v) (:func:`maresim.navigation.estimator.apply_velocity_samples`).
- RANGE: an interrogation of an acoustic beacon, whose reply the loop solves for (maresim.sim.ranging): its samples
  hold the range's drawn error and a reflected path's extra length, a kind's own ``draw`` makes them.
- ACOUSTIC_FIX: an interrogation of the vehicle from a USBL transceiver, whose reply the loop solves for and turns
  into a position fix (maresim.sim.usbl): its samples hold the errors of the range and of the two angles, and a
  reflected path's extra length.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import Field

from ..validation import Real

NonNegative = Annotated[Real, Field(ge=0.0)]
Probability = Annotated[Real, Field(ge=0.0, lt=1.0)]

#: The roles (see the module's docstring).
READING, POSITION_FIX, VELOCITY, RANGE, ACOUSTIC_FIX = 0, 1, 2, 3, 4
ROLE_NAMES = ("reading", "position fix", "velocity", "range", "acoustic fix")
#: The values of a sample of each role but READING (whose sensor declares its own): x, y; u, v; a range's error
#: and extra path; a USBL fix's range, bearing and elevation errors and extra path.
ROLE_DIMENSIONS = {POSITION_FIX: 2, VELOCITY: 2, RANGE: 2, ACOUSTIC_FIX: 4}
#: A sensor's rate when it is read on every control tick (its first sample at tick 0, one per tick).
EVERY_TICK = 0.0


def tick_count(duration: float, period: float) -> int:
    """Control ticks of a run of ``duration`` s, the one at t = 0 and the last included."""
    return int(math.floor(duration / period + 1e-9)) + 1


def delay_ticks(delay: float, duration: float, period: float) -> int:
    """A delay of ``delay`` s in ticks, at most the run's ticks: a later sample never arrives, and the
    estimator's history (one row per tick of latency) need not reach further back than the run."""
    return min(int(round(delay / period)), tick_count(duration, period))


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Setup:
    """One sensor's numbers for a run (what :meth:`SensorKind.configure` returns), in its samples' units: the
    error of a sample is ``scale * (bias + sigma * N(0, 1))`` per value (``bias`` only for a kind declared
    ``biased``), replaced by an outlier's offset (``outlier_size`` uniform, in a random direction) with
    probability ``outlier_probability``; a sample is lost with probability ``dropout`` or when taken inside one of
    the ``outages`` windows (s). It is taken at ``rate_hz`` (or EVERY_TICK) and arrives ``delay_ticks`` later."""

    sigma: float
    bias: float = 0.0
    scale: float = 1.0
    delay_ticks: int = 0
    rate_hz: float = EVERY_TICK
    dropout: float = 0.0
    outlier_probability: float = 0.0
    outlier_size: tuple[float, float] = (0.0, 0.0)
    outages: tuple[tuple[float, float], ...] = ()
    count: int | None = None


def instrument_setup(mission, sigma: float, bias: float, scale: float = 1.0) -> Setup | None:
    """The Setup of an instrument read every tick (depth, attitude, rates) with this error, in its mission units
    times ``scale`` (SI): None when every instrument is exact (maresim.sensing.records.Sensors.instruments_exact:
    the instruments are drawn all together, or not at all)."""
    return None if mission.sensors.instruments_exact else Setup(sigma=sigma, bias=bias, scale=scale)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class SensorKind:
    """One kind of sensor: ``name`` (its random stream's name too), the ``record`` of the mission file that sets
    it, ``units`` of each value of a sample (their number is its dimension), ``measures`` the first slot of the
    state (maresim.model.state.State) its values are the error of, ``role``, whether its error has a ``biased``
    term, and ``configure(mission, duration, period)`` -> Setup, or None when the mission does not fly it."""

    name: str
    description: str
    record: type
    units: tuple[str, ...]
    measures: int
    role: int
    biased: bool
    configure: Callable[[Any, float, float], Setup | None]
    draw: Callable | None = None

    @property
    def dimension(self) -> int:
        return len(self.units)

    def __post_init__(self) -> None:
        if not self.units:
            raise ValueError(f"sensor {self.name}: a sample has at least one value (its units)")
        if self.role not in range(len(ROLE_NAMES)):
            raise ValueError(f"sensor {self.name}: role {self.role!r} is not one of {ROLE_NAMES}")
        if self.role != READING and self.dimension != ROLE_DIMENSIONS[self.role]:
            raise ValueError(f"sensor {self.name}: a {ROLE_NAMES[self.role]} has {ROLE_DIMENSIONS[self.role]} "
                             f"values, it declares {self.dimension}")
