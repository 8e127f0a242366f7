"""Where a leg's modes keep their numbers: the blocks of the leg table's row and of the leg memory.

A leg table row (one leg, floats, NaN where unset) is the fields every leg has (``COMMON``), then a
block for its vertical mode, then a block for its horizontal mode. Each mode declares the fields of its
own block as a :class:`VerticalFields` or :class:`HorizontalFields` in its own module (offsets in the row)
and its kernel reads ``leg[LineLeg.START_X]``, offsets the compiler folds. The
leg memory (cleared when a leg starts) is split the same way.

What varies in length from leg to leg (a waypoints leg's points) is not in the row: the legs' variable
parts follow each other in one table, the leg data (packed once per mission), and a row holds where its
leg's part starts there and how long it is (``DATA_ADDRESS``, ``DATA_SIZE``), as MuJoCo's mjModel keeps
an address and a count per object into each of its shared arrays. A mode's kernel reads
``leg_data[int(leg[LegRow.DATA_ADDRESS]) + k]`` for k < ``leg[LegRow.DATA_SIZE]``.
"""

from __future__ import annotations

from ..layout import Fields, Layout


class LegRow(Fields):
    """The fields of every leg's row (the leg table's; a mission's leg is maresim.mission.schema.Leg)."""

    VERTICAL_MODE = 1  # the vertical mode's code (its position in the vertical registry)
    HORIZONTAL_MODE = 1  # the horizontal mode's code
    VERTICAL_THRUST = 1  # 1: the caller of a Simulation sets the fore and aft thrusts itself
    HORIZONTAL_THRUST = 1  # 1: the caller sets the port and starboard thrusts itself
    UNTIL_TIME = 1  # s since the leg began
    UNTIL_DEPTH = 1  # m
    UNTIL_ARRIVED = 1  # 1 when set
    UNTIL_LAPS = 1
    DATA_ADDRESS = 1  # where the leg's variable part starts in the leg data table (0 for a leg without one)
    DATA_SIZE = 1  # how many floats of the leg data table are the leg's (0 for a leg without a variable part)


COMMON = Layout.of("leg", LegRow)
#: Slots of the vertical mode's block; its fields start at VERTICAL_BLOCK.
VERTICAL_WIDTH = 4
VERTICAL_BLOCK = COMMON.size
#: The horizontal mode's block comes last, so that its width is what the widest mode needs.
HORIZONTAL_BLOCK = VERTICAL_BLOCK + VERTICAL_WIDTH


class Memory(Fields):
    """The leg memory every leg has: when and at what depth it started, its guidance phase, whether it has
    arrived, and the laps it has flown (the end conditions read these); then the vertical modes' memory
    (integrals of the PI loops; the yo-yo's direction, +1 diving, -1 climbing, 0 before its first tick).
    The horizontal mode's block follows (HorizontalMemory)."""

    LEG_START = 1
    START_DEPTH = 1
    PHASE = 1
    ARRIVED = 1
    LAPS = 1
    INT_Z = 1
    INT_THETA = 1
    VERTICAL_DIRECTION = 1


HORIZONTAL_MEMORY_BLOCK = Layout.of("memory", Memory).size
#: Slots of the horizontal mode's memory block.
HORIZONTAL_MEMORY_WIDTH = 7
MEMORY_SIZE = HORIZONTAL_MEMORY_BLOCK + HORIZONTAL_MEMORY_WIDTH


class External(Fields):
    """What the caller of a Simulation sets for the external parts of a leg: velocity references, or thrusts
    (port, starboard, fore, aft; N)."""

    U = 1
    R = 1
    W = 1
    Q = 1
    THRUST = 4


EXTERNAL = Layout.of("external", External)


class VerticalFields(Fields):
    """A vertical mode's fields: their offsets are in the leg row, in its vertical block (a ValueError at
    import if they do not fit)."""

    @classmethod
    def block_start(cls) -> int:
        return VERTICAL_BLOCK

    @classmethod
    def block_width(cls) -> int | None:
        return VERTICAL_WIDTH


class HorizontalFields(Fields):
    """A horizontal mode's fields: their offsets are in the leg row, in its horizontal block (the last)."""

    @classmethod
    def block_start(cls) -> int:
        return HORIZONTAL_BLOCK


class HorizontalMemory(Fields):
    """A horizontal mode's memory: its offsets are in the leg memory, in its horizontal block (a ValueError
    at import if it does not fit)."""

    @classmethod
    def block_start(cls) -> int:
        return HORIZONTAL_MEMORY_BLOCK

    @classmethod
    def block_width(cls) -> int | None:
        return HORIZONTAL_MEMORY_WIDTH
