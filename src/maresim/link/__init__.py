"""The link between maresim's plant and a vehicle's own software: a clock (lockstep, realtime, scaled), a
deliberate delay, a bounded command queue and a deadman, under which a protocol's codec only translates messages
(docs/sil.md); and a vehicle commanded by setpoints and plans written as legs (VehicleCommander)."""

from .clock import CLOCKS, Clock, TimeSource, WallTime
from .command_queue import DEFAULT_CAPACITY
from .commands import REFERENCES, REFUSALS, Command, CommandBounds
from .counters import LinkCounters
from .deadman import DEFAULT_DEADMAN
from .link import Link
from .link_log import LINK_COLUMNS, LinkEvent, LinkLog
from .vehicle import Maneuver, PlanRefused, VehicleCommander

__all__ = ["CLOCKS", "Clock", "Command", "CommandBounds", "DEFAULT_CAPACITY", "DEFAULT_DEADMAN", "LINK_COLUMNS",
           "Link", "LinkCounters", "LinkEvent", "LinkLog", "Maneuver", "PlanRefused", "REFERENCES", "REFUSALS",
           "TimeSource", "VehicleCommander", "WallTime"]
