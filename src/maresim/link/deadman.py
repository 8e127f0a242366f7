"""The deadman: a client silent for ``timeout`` seconds of mission time on a leg that takes its commands triggers
the mission's safe action (the supervisor's abort, verdict "deadman": Simulation.abort), once."""

from __future__ import annotations

import math

from ..errors import InputError, describe_value

#: The deadman of a paced link unless told otherwise (s); a lock-stepped link has none unless told (its plant
#: waits for the client, so a silent client stops the flight rather than flying it blind).
DEFAULT_DEADMAN = 1.0


def checked_timeout(value, paced: bool) -> float:
    """``deadman`` (s): None for the clock's default, a number > 0, or math.inf for none at all."""
    if value is None:
        return DEFAULT_DEADMAN if paced else math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        raise InputError([f"deadman = {describe_value(value)}: must be a number of seconds > 0 (math.inf: no "
                          f"deadman; None: {DEFAULT_DEADMAN:g} s on a paced clock, none in lockstep)"], source="Link")
    return float(value)


class Deadman:
    """Armed by the first command to reach the plant; trips when the last one reached it ``timeout`` s ago or
    more, at a tick of a leg with an external part (the other legs fly without the client). Trips once."""

    __slots__ = ("timeout", "last_heard", "tripped")

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.last_heard = math.nan  # mission time a command last reached the plant
        self.tripped = False

    def heard(self, t: float) -> None:
        self.last_heard = t

    def silence(self, t: float) -> float:
        """Mission time since a command last reached the plant (NaN before the first)."""
        return t - self.last_heard

    def trips(self, t: float, watched: bool) -> bool:
        """Whether it trips at the tick of time ``t`` (``watched``: the tick's leg takes commands)."""
        if self.tripped or not watched or not t - self.last_heard >= self.timeout - 1e-9:  # NaN: not armed
            return False
        self.tripped = True
        return True
