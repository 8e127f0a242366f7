"""The link's own log: a row per tick it flew, beside the run's log (the same ``t``), and its events."""

from __future__ import annotations

import array
import collections
import dataclasses

import numpy as np

#: The columns of a LinkLog, in order, with their units.
LINK_COLUMNS = {
    "t": "s",  # the tick's mission time (the run log's t)
    "command_age": "s",  # mission time since the newest command in effect arrived (NaN before the first)
    "applied": "1",  # commands that reached the plant at this tick
    "lateness": "s",  # wall time the tick flew after its deadline (NaN in lockstep)
    "deadman": "1",  # 1 at the tick the deadman tripped
}
#: Events kept (the oldest go first past it; the counters keep every one).
MAX_EVENTS = 1000


@dataclasses.dataclass(frozen=True, slots=True)
class LinkEvent:
    """Something the link did or refused at mission time ``t``: ``kind`` "deadman", or a refusal
    (maresim.link.commands.REFUSALS) or "dropped", with a message that says what and why."""

    t: float
    kind: str
    message: str


class LinkLog:
    """The ticks the link flew (LINK_COLUMNS, appended as they fly: 8 bytes a value) and its events."""

    __slots__ = ("_columns", "events")

    def __init__(self) -> None:
        self._columns = {name: array.array("d") for name in LINK_COLUMNS}
        self.events: collections.deque[LinkEvent] = collections.deque(maxlen=MAX_EVENTS)

    def __len__(self) -> int:
        return len(self._columns["t"])

    def appenders(self):
        """The append method of each column, in LINK_COLUMNS' order (what the link calls every tick)."""
        return tuple(self._columns[name].append for name in LINK_COLUMNS)

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name`` as a float64 array (a copy)."""
        return np.array(self._columns[name], dtype=np.float64)

    def frame(self):
        """The log as a pandas DataFrame, its units in ``attrs["units"]``."""
        import pandas

        frame = pandas.DataFrame({name: self[name] for name in LINK_COLUMNS})
        frame.attrs["units"] = dict(LINK_COLUMNS)
        return frame
