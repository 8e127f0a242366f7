"""The link's clock: what makes the plant advance a control period (docs/sil.md, "The clocks").

- ``lockstep``: the client does (Link.advance): the plant waits for it, the flight is deterministic and goes as
  fast as both sides go; a lock-stepped flight logs what the same commands given to a Simulation log, bit for bit.
- ``realtime``: the wall clock does, a control period of mission time per control period of wall time.
- ``scaled``: the wall clock times ``rate`` (k > 1 faster than real time, k < 1 slower).

The wall clock is read through a time source (``now()`` in seconds, ``sleep(seconds)``): WallTime by default,
a fake one in tests, so that the pacing's logic is tested without timing a loaded machine.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Protocol

from ..errors import InputError, describe_value

#: The clocks a link may run on.
CLOCKS = ("lockstep", "realtime", "scaled")
#: The rates a scaled clock accepts: from a thousandth of real time to a thousand times faster.
RATE_RANGE = (1e-3, 1e3)


class TimeSource(Protocol):
    """Where a paced link reads the wall clock: ``now()`` (s, monotonic) and ``sleep(seconds)``."""

    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class WallTime:
    """The machine's monotonic clock (time.monotonic) and time.sleep."""

    now = staticmethod(time.monotonic)
    sleep = staticmethod(time.sleep)


@dataclasses.dataclass(frozen=True, slots=True)
class Clock:
    """A clock of CLOCKS and its ``rate``: seconds of mission time per second of wall time (1 but for scaled)."""

    kind: str
    rate: float = 1.0

    @property
    def paced(self) -> bool:
        """Whether the wall clock makes the ticks (realtime, scaled), rather than the client (lockstep)."""
        return self.kind != "lockstep"

    @classmethod
    def checked(cls, kind, rate=1.0) -> Clock:
        """The clock ``kind`` at ``rate``, or an InputError that says what is wrong."""
        if kind not in CLOCKS:
            raise InputError([f"clock = {describe_value(kind)}: must be one of {', '.join(CLOCKS)}"], source="Link")
        low, high = RATE_RANGE
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not low <= rate <= high:
            raise InputError([f"rate = {describe_value(rate)}: must be a number in [{low:g}, {high:g}] (seconds of "
                              f"mission time per second of wall time)"], source="Link")
        if kind != "scaled" and rate != 1.0:
            raise InputError([f"rate = {rate!r} with clock = {kind!r}: only the scaled clock takes a rate (use "
                              f"clock = 'scaled', or leave rate at 1)"], source="Link")
        return cls(kind, float(rate))


class Pacer:
    """The wall-clock deadlines of a paced link: its k-th tick after start (k = 0 the first) is due at
    ``start + k * period / rate`` of wall time, and ``mission_now`` is the mission time that wall time stands for.
    A tick flown late does not move the later deadlines: the link catches up, and logs each tick's lateness."""

    __slots__ = ("rate", "period", "source", "origin", "first_time")

    def __init__(self, rate: float, period: float, source: TimeSource) -> None:
        self.rate, self.period, self.source = rate, period, source
        self.origin = math.nan  # wall time of the first tick, once started

    @property
    def started(self) -> bool:
        return self.origin == self.origin

    def start(self, t: float) -> None:
        """Start the clock now, at the flight's mission time ``t`` (the next tick's)."""
        self.origin, self.first_time = self.source.now(), t

    def deadline(self, tick: int) -> float:
        """The wall time the ``tick``-th tick after start is due at."""
        return self.origin + tick * self.period / self.rate

    def mission_now(self) -> float:
        """The mission time the wall clock stands for now (the tick's time and the commands' stamps)."""
        return self.first_time + (self.source.now() - self.origin) * self.rate

    def wait(self, tick: int) -> float:
        """Sleep until the ``tick``-th tick after start is due; its lateness (wall s, >= 0): how long after its deadline it flies."""
        deadline = self.deadline(tick)
        early = deadline - self.source.now()
        if early > 0.0:
            self.source.sleep(early)
        return max(0.0, self.source.now() - deadline)
