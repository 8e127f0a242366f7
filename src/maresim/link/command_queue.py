"""The commands on their way to the plant: a bounded FIFO in order of arrival (each due no earlier than the one
before it: maresim.link.delay), safe to fill from one thread while another flies the ticks."""

from __future__ import annotations

import collections
import threading

from ..errors import InputError, describe_value
from .commands import Command

#: The queue's default capacity: 10 s of commands at the 100 Hz control rate. A burst beyond it drops the oldest.
DEFAULT_CAPACITY = 1024


class CommandQueue:
    """At most ``capacity`` commands not yet due. ``put`` of one more than that discards the oldest (the newest
    is what a zero-order hold would fly) and says so; ``take_due(t)`` removes and returns those due by ``t``."""

    __slots__ = ("capacity", "_commands", "lock")

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or not 1 <= capacity <= 10_000_000:
            raise InputError([f"queue = {describe_value(capacity)}: must be a whole number of commands in "
                              f"[1, 10,000,000]"], source="Link")
        self.capacity = capacity
        self._commands: collections.deque[Command] = collections.deque()
        #: Held by whoever reads or changes the queue (the link holds it over a command's whole arrival).
        self.lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._commands)

    @property
    def last_due(self) -> float:
        """When the newest command in the queue is due (-inf when it is empty). Caller holds the lock."""
        return self._commands[-1].due if self._commands else float("-inf")

    def put(self, command: Command) -> bool:
        """Queue ``command``; True if the oldest was dropped to make room. Caller holds the lock."""
        dropped = len(self._commands) >= self.capacity
        if dropped:
            self._commands.popleft()
        self._commands.append(command)
        return dropped

    def take_due(self, t: float) -> list[Command]:
        """The commands due by ``t`` (s, with 1e-9 s of rounding), oldest first, out of the queue."""
        commands = self._commands
        try:  # the usual tick: nothing due, no lock taken (a deque's reads are atomic)
            if commands[0].due > t + 1e-9:
                return []
        except IndexError:
            return []
        with self.lock:
            due = []
            while commands and commands[0].due <= t + 1e-9:
                due.append(commands.popleft())
            return due
