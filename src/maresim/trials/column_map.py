"""A trial's column map: which column of a vehicle's own log holds which of maresim's channels, in which unit.

The map is a TOML file (or a dict with its structure, as ``tomllib`` reads it; docs/trials.md)::

    [columns]                     # maresim's name = the log's column (and its unit when not SI)
    t = "time_s"
    theta = { column = "pitch_deg", unit = "deg" }
    f_port_cmd = { column = "thr_port_pct", unit = "N", scale = 0.4 }   # value x scale is in N

    [imc]                         # an LSTS IMC log (Data.lsf): its thrusters and their full scale
    thrusters = { 0 = "f_port_cmd", 1 = "f_starboard_cmd" }
    full_scale = 40.0             # N at actuation 1 (or one per thruster: { 0 = 40.0, 1 = 40.0 })

A channel's SI value is the column's value times ``scale`` (default 1), converted from ``unit`` (default the
channel's own SI unit, maresim.sim.log_units.LOG_UNITS) to SI.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import InputError, describe_value
from ..sim.log_units import LOG_UNITS

#: A unit's name -> (the SI unit it converts to, the factor to it). Times in s or ms, lengths in m,
#: angles in rad or deg, speeds in m/s or knots, angular rates in rad/s or deg/s, forces in N.
UNITS: dict[str, tuple[str, float]] = {
    "s": ("s", 1.0), "ms": ("s", 1e-3),
    "m": ("m", 1.0),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0),
    "m/s": ("m/s", 1.0), "kn": ("m/s", 1852.0 / 3600.0),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0),
    "N": ("N", 1.0),
}
#: The channels a map may name: every column of maresim's log with a physical unit (not a mode, flag or index).
CHANNEL_UNITS: dict[str, str] = {name: unit for name, unit in LOG_UNITS.items()
                                 if unit in {si for si, _ in UNITS.values()}}
#: The channel every trial must have: its time (s).
REQUIRED_CHANNELS = ("t",)
#: The keys of a [columns] entry given as a table.
_ENTRY_KEYS = ("column", "unit", "scale")
#: The keys of the [imc] table, and the DVL messages ``dvl`` chooses between (maresim.trials.imc).
_IMC_KEYS = ("thrusters", "full_scale", "dvl", "entities")
DVL_MESSAGES = {"water": "WaterVelocity", "ground": "GroundVelocity"}


@dataclasses.dataclass(frozen=True)
class MappedColumn:
    """One channel of the map: the log's ``column``, its ``unit`` and ``scale``; SI = value x scale x factor."""

    column: str
    unit: str
    scale: float = 1.0

    @property
    def factor(self) -> float:
        """What a value of the column is multiplied by to be in SI."""
        return self.scale * UNITS[self.unit][1]

    def describe(self) -> str:
        scale = f" x {self.scale:g}" if self.scale != 1.0 else ""
        return f"{self.column} [{self.unit}]{scale}"


@dataclasses.dataclass(frozen=True)
class ImcMap:
    """The [imc] table: thruster id -> maresim's commanded-thrust channel, the thrust (N) at actuation 1 per
    id, the DVL message read as u, v, w (``water``: WaterVelocity, ``ground``: GroundVelocity), and the
    entity (src_ent) to read a message from when several publish it."""

    thrusters: dict[int, str] = dataclasses.field(default_factory=dict)
    full_scale: dict[int, float] = dataclasses.field(default_factory=dict)
    dvl: str = "water"
    entities: dict[str, int] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class ColumnMap:
    """A parsed column map; ``origin`` is its file (or ``"a dict"``), named in every error about it."""

    columns: dict[str, MappedColumn]
    imc: ImcMap | None
    origin: str


#: The thrust channels an IMC SetThrusterActuation may fill: the commanded ones (f_port_cmd ...).
COMMAND_CHANNELS = tuple(name for name in CHANNEL_UNITS if name.startswith("f_") and name.endswith("_cmd"))


def load_column_map(columns: str | os.PathLike[str] | Mapping[str, Any]) -> ColumnMap:
    """The column map in the TOML file ``columns`` (or the dict of its structure), checked: InputError naming
    the map, the key, the value and what was expected."""
    if isinstance(columns, Mapping):
        origin, table = "column map (a dict)", columns
    else:
        path = Path(columns)
        origin = f"column map {path}"
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(["does not exist"], source=origin) from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InputError([f"cannot be read as TOML: {exc}"], source=origin) from None
    unknown = [key for key in table if key not in ("columns", "imc")]
    if unknown:
        raise InputError([f"{unknown[0]}: not a table of a column map; expected [columns] and/or [imc]"],
                         source=origin)
    entries = table.get("columns", {})
    if not isinstance(entries, Mapping):
        raise InputError([f"columns = {describe_value(entries)}: expected a table (name = \"column\")"], source=origin)
    mapped = {name: _entry(name, entry, origin) for name, entry in entries.items()}
    imc = _imc(table["imc"], origin) if "imc" in table else None
    return ColumnMap(mapped, imc, origin)


def _entry(name: str, entry: Any, origin: str) -> MappedColumn:
    if name not in CHANNEL_UNITS:
        raise InputError([f"columns.{name}: not a channel of maresim's log; expected one of "
                          f"{', '.join(CHANNEL_UNITS)}"], source=origin)
    si = CHANNEL_UNITS[name]
    if isinstance(entry, str):
        return MappedColumn(entry, si)
    if not isinstance(entry, Mapping):
        raise InputError([f"columns.{name} = {describe_value(entry)}: expected the log's column name, or a table "
                          f"{{ column = \"...\", unit = \"...\", scale = ... }}"], source=origin)
    extra = [key for key in entry if key not in _ENTRY_KEYS]
    if extra:
        raise InputError([f"columns.{name}.{extra[0]}: unknown key; expected {', '.join(_ENTRY_KEYS)}"], source=origin)
    column, unit, scale = entry.get("column"), entry.get("unit", si), entry.get("scale", 1.0)
    if not isinstance(column, str) or not column:
        raise InputError([f"columns.{name}.column = {describe_value(column)}: expected the log's column name "
                          f"(a string)"], source=origin)
    if unit not in UNITS:
        raise InputError([f"columns.{name}.unit = {describe_value(unit)} (column {column!r}): unknown unit; expected "
                          f"one of {', '.join(u for u, (to, _) in UNITS.items() if to == si)} for {name} ({si})"],
                         source=origin)
    if UNITS[unit][0] != si:
        raise InputError([f"columns.{name}.unit = {unit!r} (column {column!r}): not a unit of {name}; expected one of "
                          f"{', '.join(u for u, (to, _) in UNITS.items() if to == si)} ({si})"], source=origin)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale == 0:
        raise InputError([f"columns.{name}.scale = {describe_value(scale)} (column {column!r}): expected a finite "
                          f"non-zero number"], source=origin)
    return MappedColumn(column, unit, float(scale))


def _imc(table: Any, origin: str) -> ImcMap:
    if not isinstance(table, Mapping):
        raise InputError([f"imc = {describe_value(table)}: expected a table"], source=origin)
    extra = [key for key in table if key not in _IMC_KEYS]
    if extra:
        raise InputError([f"imc.{extra[0]}: unknown key; expected {', '.join(_IMC_KEYS)}"], source=origin)
    thrusters = _id_table(table.get("thrusters", {}), "imc.thrusters", origin)
    for thruster, name in thrusters.items():
        if name not in COMMAND_CHANNELS:
            raise InputError([f"imc.thrusters.{thruster} = {describe_value(name)}: expected one of "
                              f"{', '.join(COMMAND_CHANNELS)} (SetThrusterActuation is a command)"], source=origin)
    if len(set(thrusters.values())) < len(thrusters):
        raise InputError([f"imc.thrusters = {describe_value(thrusters)}: two thrusters fill one channel"],
                         source=origin)
    scale = table.get("full_scale")
    if thrusters and scale is None:
        raise InputError(["imc.full_scale: missing; expected the thrust (N) at actuation 1, one number or a table "
                          "per thruster id"], source=origin)
    per_id = _id_table(scale, "imc.full_scale", origin) if isinstance(scale, Mapping) else {
        thruster: scale for thruster in thrusters}
    for thruster, value in per_id.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or not math.isfinite(value):
            raise InputError([f"imc.full_scale = {describe_value(value)} (thruster {thruster}): expected a thrust "
                              f"> 0 in N"], source=origin)
    missing = [thruster for thruster in thrusters if thruster not in per_id]
    if missing:
        raise InputError([f"imc.full_scale: no value for thruster {missing[0]}"], source=origin)
    dvl = table.get("dvl", "water")
    if dvl not in DVL_MESSAGES:
        raise InputError([f"imc.dvl = {describe_value(dvl)}: expected one of {', '.join(DVL_MESSAGES)}"], source=origin)
    entities = table.get("entities", {})
    if not isinstance(entities, Mapping) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                     for v in entities.values()):
        raise InputError([f"imc.entities = {describe_value(entities)}: expected a table message = entity id "
                          f"(src_ent)"], source=origin)
    return ImcMap(dict(thrusters), {k: float(per_id[k]) for k in thrusters}, dvl, dict(entities))


def _id_table(table: Any, key: str, origin: str) -> dict[int, Any]:
    """A table keyed by thruster ids (TOML keys are strings: ``0 = ...``) as {id: value}."""
    if not isinstance(table, Mapping):
        raise InputError([f"{key} = {describe_value(table)}: expected a table thruster id = value"], source=origin)
    result = {}
    for text, value in table.items():
        try:
            thruster = int(text)
        except (TypeError, ValueError):
            raise InputError([f"{key}.{text}: not a thruster id; expected a whole number 0-255"],
                             source=origin) from None
        if not 0 <= thruster <= 255:
            raise InputError([f"{key}.{text}: not a thruster id; expected a whole number 0-255"], source=origin)
        result[thruster] = value
    return result
