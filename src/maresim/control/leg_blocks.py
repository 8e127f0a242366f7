"""Where a leg's modes keep their numbers: the blocks of the leg table's row and of the leg memory.

A leg table row (one leg, floats, NaN where unset) is the fields every leg has (``COMMON``), then a
block for its vertical mode, then a block for its horizontal mode. Each mode declares the fields of its
own block as a :class:`~maresim.layout.Layout` in its own module and its kernel reads
``leg[VERTICAL_BLOCK + FIELD]`` or ``leg[HORIZONTAL_BLOCK + FIELD]``, offsets the compiler folds. The
leg memory (cleared when a leg starts) is split the same way.

What varies in length from leg to leg (a waypoints leg's points) is not in the row: the legs' variable
parts follow each other in one table, the leg data (packed once per mission), and a row holds where its
leg's part starts there and how long it is (``DATA_ADDRESS``, ``DATA_SIZE``), as MuJoCo's mjModel keeps
an address and a count per object into each of its shared arrays. A mode's kernel reads
``leg_data[int(leg[DATA_ADDRESS]) + k]`` for k < ``leg[DATA_SIZE]``.
"""

from __future__ import annotations

from ..layout import Layout, publish

#: The fields of every leg's row.
COMMON = Layout(
    "leg",
    VERTICAL_MODE=1,  # the vertical mode's code (its position in the vertical registry)
    HORIZONTAL_MODE=1,  # the horizontal mode's code
    VERTICAL_THRUST=1,  # 1: the caller of a Simulation sets the fore and aft thrusts itself
    HORIZONTAL_THRUST=1,  # 1: the caller sets the port and starboard thrusts itself
    UNTIL_TIME=1,  # s since the leg began
    UNTIL_DEPTH=1,  # m
    UNTIL_ARRIVED=1,  # 1 when set
    UNTIL_LAPS=1,
    DATA_ADDRESS=1,  # where the leg's variable part starts in the leg data table (0 for a leg without one)
    DATA_SIZE=1,  # how many floats of the leg data table are the leg's (0 for a leg without a variable part)
)
#: Slots of the vertical mode's block; its fields start at VERTICAL_BLOCK.
VERTICAL_WIDTH = 4
VERTICAL_BLOCK = COMMON.size
#: The horizontal mode's block comes last, so that its width is what the widest mode needs.
HORIZONTAL_BLOCK = VERTICAL_BLOCK + VERTICAL_WIDTH

#: The leg memory every leg has: when and at what depth it started, its guidance phase, whether it has
#: arrived, and the laps it has flown (the end conditions read these).
COMMON_MEMORY = Layout("memory", M_LEG_START=1, M_START_DEPTH=1, M_PHASE=1, M_ARRIVED=1, M_LAPS=1)
#: The vertical modes' memory (integrals of the PI loops; the yo-yo's direction, +1 diving, -1 climbing,
#: 0 before its first tick), then the horizontal mode's block.
VERTICAL_MEMORY = Layout("vertical memory", M_INT_Z=1, M_INT_THETA=1, M_VERTICAL_DIRECTION=1)
VERTICAL_MEMORY_BLOCK = COMMON_MEMORY.size
HORIZONTAL_MEMORY_BLOCK = VERTICAL_MEMORY_BLOCK + VERTICAL_MEMORY.size
#: Slots of the horizontal mode's memory block.
HORIZONTAL_MEMORY_WIDTH = 7
MEMORY_SIZE = HORIZONTAL_MEMORY_BLOCK + HORIZONTAL_MEMORY_WIDTH

publish(globals(), COMMON.offsets)
publish(globals(), COMMON_MEMORY.offsets)
publish(globals(), {name: VERTICAL_MEMORY_BLOCK + offset for name, offset in VERTICAL_MEMORY.offsets.items()})


#: What the caller of a Simulation sets for the external parts of a leg: velocity references, or thrusts
#: (port, starboard, fore, aft; N).
EXTERNAL = Layout("external", E_U=1, E_R=1, E_W=1, E_Q=1, E_THRUST=4)
publish(globals(), EXTERNAL.offsets)


def _placed(layout: Layout, start: int, width: int | None) -> dict[str, int]:
    if width is not None and layout.size > width:
        raise ValueError(f"{layout.name}: {layout.size} slots, its block has {width} (maresim.control.leg_blocks)")
    return {name: start + offset for name, offset in layout.offsets.items()}


def vertical_fields(layout: Layout) -> dict[str, int]:
    """The offsets in a leg row of a vertical mode's fields (a ValueError at import if they do not fit)."""
    return _placed(layout, VERTICAL_BLOCK, VERTICAL_WIDTH)


def horizontal_fields(layout: Layout) -> dict[str, int]:
    """The offsets in a leg row of a horizontal mode's fields."""
    return _placed(layout, HORIZONTAL_BLOCK, None)


def horizontal_memory(layout: Layout) -> dict[str, int]:
    """The offsets in the leg memory of a horizontal mode's memory (a ValueError if it does not fit)."""
    return _placed(layout, HORIZONTAL_MEMORY_BLOCK, HORIZONTAL_MEMORY_WIDTH)
