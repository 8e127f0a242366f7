"""The thrusters block: the allocation of each pair's differential mode within the thrust limits
(maresim.control.allocation), each thruster's efficiency (the plant settings' thrust scale times its fault),
and the commanded and delivered thrusts logged (delivered: the first-order lag's state for a lagged thruster)."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..control.allocation import allocate_pair
from ..model.packed import VehicleParams
from ..model.state import State
from .block import Block
from .settings import Settings
from .tables import Column


@inline_kernel
def tick(row, state, plant, settings, commands, applied, efficiency, fault_efficiency):
    applied[0], applied[1] = allocate_pair(commands[0], commands[1], plant[VehicleParams.MAX_FORCE])
    applied[2], applied[3] = allocate_pair(commands[2], commands[3], plant[VehicleParams.MAX_FORCE + 2])
    for k in range(4):
        efficiency[k] = settings[Settings.THRUST_SCALE] * fault_efficiency[k]
        limit = plant[VehicleParams.MAX_FORCE + k]
        lagged = plant[VehicleParams.TIME_CONSTANT + k] > 0.0
        delivered = state[State.THRUST_PORT + k] if lagged else min(max(applied[k], -limit), limit)
        row[Column.F_PORT + k] = efficiency[k] * delivered
        row[Column.F_PORT_CMD + k] = commands[k]


BLOCK = Block(name="thrusters", description="allocation within the thrust limits; thrusts commanded and delivered",
              tick=tick, columns=tuple(field for field in Column if Column.F_PORT <= field <= Column.F_AFT_CMD))
