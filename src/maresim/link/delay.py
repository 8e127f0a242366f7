"""The delay a link puts on every command, on purpose: ``latency`` (s) plus a jitter drawn uniformly in
[0, ``jitter``) s from a stream of the run's seed, so that a user can reproduce the loss of synchronism the paper
saw between the simulator and the vehicle's computer, and measure what it costs their controller. Commands never
overtake one another (a command is due no earlier than the one before it), as on a serial line or a TCP stream:
the zero-order hold always holds the newest command that has arrived."""

from __future__ import annotations


import numpy as np

from ..errors import InputError, describe_value

#: The spawn key of the jitter's stream under the mission's seed: apart from the sensors' streams (children 0, 1,
#: ... of SeedSequence(seed), maresim.sensing.draws) whatever sensors are registered ("link" in ASCII).
JITTER_STREAM = 0x6C696E6B
#: The largest delay a link takes (s): past it a command would outlive any deadman worth having.
MAX_DELAY = 60.0


def checked_delay(name: str, value) -> float:
    """``latency`` or ``jitter`` (s): a number in [0, MAX_DELAY]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= MAX_DELAY:
        raise InputError([f"{name} = {describe_value(value)}: must be a number of seconds in [0, {MAX_DELAY:g}]"],
                         source="Link")
    return float(value)


class CommandDelay:
    """Each command's delay: ``latency + jitter * u``, u uniform in [0, 1) from the stream JITTER_STREAM of
    ``seed`` (drawn only when jitter > 0, one draw per accepted command, in the order they arrive)."""

    __slots__ = ("latency", "jitter", "_random")

    def __init__(self, latency: float, jitter: float, seed: int) -> None:
        self.latency, self.jitter = checked_delay("latency", latency), checked_delay("jitter", jitter)
        self._random = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(JITTER_STREAM,))).random

    def draw(self) -> float:
        return self.latency + self.jitter * self._random() if self.jitter > 0.0 else self.latency


__all__ = ["CommandDelay", "JITTER_STREAM", "MAX_DELAY", "checked_delay"]
