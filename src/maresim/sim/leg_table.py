"""The legs of a mission as the float tables the compiled loop reads: one row per leg, NaN where unset,
and the leg data, the legs' variable-length parts one after the other.

A row is the fields every leg has, then its vertical mode's block, then its horizontal mode's
(:mod:`maresim.control.leg_blocks`); each mode packs its own block from its mission record, and a mode
with a variable part (``Mode.data``: a path's points) has it in the leg data at the row's
(DATA_ADDRESS, DATA_SIZE).
"""

from __future__ import annotations

import numpy as np

from ..control.leg_blocks import HORIZONTAL_BLOCK, VERTICAL_BLOCK, VERTICAL_WIDTH, LegRow
from ..control.vertical_modes import DEFAULT_VERTICAL, VERTICAL, VERTICAL_CODES
from ..control import vertical_modes
from ..guidance import registry as horizontal_registry
from ..guidance.registry import HORIZONTAL, HORIZONTAL_CODES

#: A row: every leg's fields, the vertical block, and the horizontal block as wide as the widest mode's.
LEG_WIDTH = HORIZONTAL_BLOCK + max(mode.fields.size for mode in HORIZONTAL)
assert VERTICAL_BLOCK + max(mode.fields.size for mode in VERTICAL) <= HORIZONTAL_BLOCK == VERTICAL_BLOCK + VERTICAL_WIDTH


def _write_block(row: np.ndarray, start: int, layout, values: dict) -> None:
    """The fields of one mode's block, each given once (the mode's pack names them all)."""
    block = layout.pack(**values) if layout.size else np.empty(0)
    row[start:start + layout.size] = block


def _horizontal_or_default(horizontal):
    if horizontal is None:
        return horizontal_registry.BY_NAME[horizontal_registry.DEFAULT_HORIZONTAL].record()
    return horizontal


def leg_data(horizontal) -> np.ndarray:
    """The variable part of a leg (its horizontal mode's Mode.data; empty for a mode without one)."""
    horizontal = _horizontal_or_default(horizontal)
    mode = horizontal_registry.BY_NAME[horizontal.mode]
    return np.empty(0) if mode.data is None else np.asarray(mode.data(horizontal), dtype=float).reshape(-1)


def leg_row(vertical, horizontal, until, data_address: int = 0, data_size: int | None = None) -> np.ndarray:
    """One leg as a row of the leg table from its mission records (a missing part is its default), its variable
    part (leg_data, of ``data_size`` floats: computed when not given) at ``data_address`` of the leg data table."""
    row = np.full(LEG_WIDTH, np.nan)
    if vertical is None:
        name, values = DEFAULT_VERTICAL
    else:
        name, values = vertical.mode, vertical_modes.BY_NAME[vertical.mode].pack(vertical)
    _write_block(row, VERTICAL_BLOCK, vertical_modes.BY_NAME[name].fields, values)
    row[LegRow.VERTICAL_MODE] = VERTICAL_CODES[name]
    row[LegRow.VERTICAL_THRUST] = float(getattr(vertical, "control", None) == "thrust")
    horizontal = _horizontal_or_default(horizontal)
    mode = horizontal_registry.BY_NAME[horizontal.mode]
    _write_block(row, HORIZONTAL_BLOCK, mode.fields, mode.pack(horizontal))
    row[LegRow.HORIZONTAL_MODE] = HORIZONTAL_CODES[horizontal.mode]
    row[LegRow.HORIZONTAL_THRUST] = float(getattr(horizontal, "control", None) == "thrust")
    row[LegRow.UNTIL_TIME] = np.nan if until.time is None else until.time
    row[LegRow.UNTIL_DEPTH] = np.nan if until.depth is None else until.depth
    row[LegRow.UNTIL_ARRIVED] = 1.0 if until.arrived else np.nan
    row[LegRow.UNTIL_LAPS] = np.nan if until.laps is None else until.laps
    row[LegRow.DATA_ADDRESS] = data_address
    row[LegRow.DATA_SIZE] = leg_data(horizontal).size if data_size is None else data_size
    return row


def leg_tables(legs) -> tuple[np.ndarray, np.ndarray]:
    """The leg table (a row per leg) and the leg data (each leg's variable part, in leg order) of the legs,
    each given as its (vertical, horizontal, until) records: packed once per mission."""
    rows, parts, address = [], [], 0
    for vertical, horizontal, until in legs:
        parts.append(leg_data(horizontal))
        rows.append(leg_row(vertical, horizontal, until, address, parts[-1].size))
        address += parts[-1].size
    table = np.array(rows, dtype=float).reshape(len(rows), LEG_WIDTH)
    return table, np.concatenate([np.empty(0), *parts])
