"""The instruments' blocks of the control tick (maresim.sim.block): what the depth gauge, the attitude sensor and
the rate gyros read (maresim.sensing.instruments.read_instruments: the depth gauge the pressure depth), and the log of everything the controllers read."""

from __future__ import annotations

from ..compiled import inline_kernel
from .block import Block
from .tables import Column, MEASURED_WIDTH
from ..sensing.instruments import read_instruments


@inline_kernel
def log_measured(row, nav, logs_measured):
    """The measured columns: the navigation state the controllers read this tick, in a log that has them."""
    if logs_measured:
        for i in range(MEASURED_WIDTH):
            row[Column.MEASURED + i] = nav[i]


INSTRUMENTS = Block(name="instruments", description="depth, attitude and rates as the instruments read them",
                    tick=read_instruments)
MEASURED = Block(name="measured", description="what the controllers read, logged ([sensors] with noise)",
                 tick=log_measured, columns=(Column.MEASURED,))
