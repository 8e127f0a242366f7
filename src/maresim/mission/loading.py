"""Reading mission files: TOML, overrides, types, the rules that need the vehicle, and the two vehicles.

:func:`load_mission` reads a file; :func:`mission_from_dict` takes its contents as a dict. Both give
a :class:`LoadedMission` with the controllers' nominal vehicle and its gains and the plant's vehicle
(perturbed by ``[plant]``), or raise one :class:`~maresim.errors.InputError` listing every problem
found, each as ``key.path = value: rule``. Checking happens in two passes: the types first (unknown
keys, wrong types, missing fields, fixed bounds, the length of the lists); if they pass, the vehicles
and the gains are loaded and the rules that need them, look across fields, or bound a quantity to
its plausible range are checked together, and so is the memory the run would need. The limits are
explained in ``docs/limits.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
import tomllib
import typing
from pathlib import Path
from types import UnionType
from typing import Annotated, Any

import numpy as np
import tomli_w
from pydantic import TypeAdapter, ValidationError

from ..control.mode import FIGURES
from ..control.vertical_modes import BY_NAME as VERTICAL_BY_NAME
from ..control.vertical_modes import DEFAULT_VERTICAL, VERTICAL
from ..control.gains import GAINS_KEY, Gains, gains_problems, load_gains, merged_overrides, override_gains
from ..errors import InputError, describe_value
from ..model.perturbation import scaled_vehicle
from ..model.vehicle import Vehicle
from ..model.waves import wave_problems
from ..model.vehicle_file import builtin_vehicles, gains_path_for, load_vehicle, resolve_vehicle_path, vehicle_from_dict
from ..navigation.contract import MEASUREMENT_KINDS
from ..navigation.registry import TAKES
from ..sensing import draws
from ..sensing.acoustic import AcousticPositioning
from ..sensing.lbl import LblPositioning, emission_times
from ..sensing.usbl import UsblPositioning, interrogation_times
from ..sensing.registry import READINGS, SENSORS
from ..sensing.table import SAMPLE_WIDTH
from ..sim.tables import PING_WIDTH, USBL_PING_WIDTH
from ..sim.plant_settings import PITCH_MARGIN_DEG, PLANT_STEP, PlantSettings
from ..validation import (  # noqa: F401  (the mission's, declared with the limits; the modes check some)
    COORDINATE, HEADING, LINE_LENGTH, TURN_RATE,
)
from ..validation import (
    DEPTH_LIMIT, DISTANCE_LIMIT, SPEED_LIMIT, Range, apply_overrides, describe_error, format_key_path, read_toml, validate_into,
)
from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from ..guidance.registry import DEFAULT_HORIZONTAL, HORIZONTAL
from ..version import __version__
from .schema import REQUIREMENT_METRICS, Leg, Mission, Positioning

#: Horizontal modes that fly at a commanded forward speed u in (0, top speed].
GUIDED_MODES = tuple(mode.name for mode in HORIZONTAL if mode.guided)
#: Horizontal modes whose leg can end with ``until.arrived``, and with ``until.laps``.
ARRIVING_MODES = tuple(mode.name for mode in HORIZONTAL if "arrived" in mode.ends)
LAPPING_MODES = tuple(mode.name for mode in HORIZONTAL if "laps" in mode.ends)
#: What a leg without a vertical or horizontal part flies (see :class:`~maresim.mission.schema.Leg`).
DEFAULT_VERTICAL_MODE, DEFAULT_HORIZONTAL_MODE = DEFAULT_VERTICAL[0], DEFAULT_HORIZONTAL

# --- what a leg reports ----------------------------------------------------------------------------

#: Entries of every leg's summary (maresim.report.metrics.leg_metrics).
EVERY_LEG_ENTRIES = ("name", "index", "vertical_mode", "horizontal_mode", "start_time", "end_time", "duration",
                     "end_condition_met", "ticks", "saturated_fraction", "thrust_effort")
#: The figures a leg adds by what it flies: (the part of the leg, its modes, the figures), from the
#: families of figures the registries' modes declare.
MODE_FIGURES = tuple(
    (part, names, FIGURES[family])
    for part, registry in (("vertical", VERTICAL), ("horizontal", HORIZONTAL))
    for family in FIGURES
    if (names := tuple(mode.name for mode in registry if family in mode.metrics))
)
#: The figures every leg of a mission with a ``[positioning]`` section adds (it flies on estimates).
POSITIONING_FIGURES = ("estimation_error_rms", "estimation_error_max", "estimation_error_within_own_95_fraction",
                       "fixes_received", "fixes_lost", "estimator_resets",
                       "fixes_accepted_fraction", "outliers_received", "outliers_rejected_fraction",
                       "good_fixes_rejected_fraction")
#: The figures every leg of a run with acoustic ranges adds (maresim.report.metrics.range_figures).
RANGE_FIGURES = ("ranges_received", "ranges_rejected", "ranges_lost")


def leg_modes(leg: Leg) -> tuple[str, str]:
    """The vertical and horizontal modes a leg flies, a missing part being its default."""
    vertical = DEFAULT_VERTICAL_MODE if leg.vertical is None else leg.vertical.mode
    return vertical, DEFAULT_HORIZONTAL_MODE if leg.horizontal is None else leg.horizontal.mode


def leg_entries(vertical_mode: str, horizontal_mode: str, positioning: bool, ranges: bool = False) -> tuple[str, ...]:
    """The entries of the summary of a leg flying these modes, in a mission with or without positioning, and
    with or without acoustic ranges."""
    modes = {"vertical": vertical_mode, "horizontal": horizontal_mode}
    entries = list(EVERY_LEG_ENTRIES)
    for part, part_modes, figures in MODE_FIGURES:
        if modes[part] in part_modes:
            entries.extend(figure for figure in figures if figure not in entries)
    return tuple(entries) + (POSITIONING_FIGURES if positioning else ()) + (RANGE_FIGURES if ranges else ())


def _reported_by(figure: str) -> str:
    """Which legs report ``figure``, in words."""
    if figure in EVERY_LEG_ENTRIES:
        return "every leg"
    if figure in POSITIONING_FIGURES:
        return "every leg of a mission with a [positioning] section"
    kinds = [f"{part} mode is {' or '.join(map(repr, modes))}" for part, modes, figures in MODE_FIGURES
             if figure in figures]
    return "legs whose " + " or whose ".join(kinds)


def _legs_text(legs: typing.Sequence[Leg], shown: int = 5) -> str:
    text = ", ".join(f"{leg.name!r} ({'/'.join(leg_modes(leg))})" for leg in legs[:shown])
    return text + (f" and {len(legs) - shown} more" if len(legs) > shown else "")


def _requirement_problems(mission: Mission) -> list[str]:
    """Requirements of unknown figures, and of figures no leg reports (they would pass every run)."""
    reported = {entry for leg in mission.legs
                for entry in leg_entries(*leg_modes(leg), positioning=mission.positioning is not None,
                            ranges=isinstance(mission.positioning, LblPositioning))}
    problems = []
    for name, bound in mission.requirements.items():
        if name not in REQUIREMENT_METRICS:
            problems.append(f"requirements.{name} = {bound!r}: unknown figure; allowed: {', '.join(REQUIREMENT_METRICS)}")
        elif mission.legs and name not in reported:
            positioning = "" if mission.positioning is not None else "; this mission has no [positioning] section"
            problems.append(
                f"requirements.{name} = {bound!r}: no leg of this mission reports {name}, so every run would pass it "
                f"unchecked; it is reported by {_reported_by(name)} (the legs here, vertical/horizontal: "
                f"{_legs_text(mission.legs)}{positioning})"
            )
    return problems


# --- limits on what a run may ask for --------------------------------------------------------------

#: At most this many legs, positioning outages and faults: `maresim run` draws every leg, and took 17 s for
#: 1,000 one-tick legs, 200 s for 10,000 (see docs/limits.md).
MAX_LIST_LENGTH = 1_000
#: The memory a run may ask for by default (bytes), unless MARESIM_MEMORY_LIMIT or ``memory_limit`` says.
DEFAULT_MEMORY_LIMIT = 4 * 1024 ** 3
MEMORY_LIMIT_VARIABLE = "MARESIM_MEMORY_LIMIT"
_UNITS = {"": 1, "B": 1, "KiB": 1024, "MiB": 1024 ** 2, "GiB": 1024 ** 3, "TiB": 1024 ** 4}
#: Floats per sample of a varying current (maresim.model.current.CurrentProfile): time and velocity.
CURRENT_WIDTH = 1 + 3


def resolve_memory_limit(value: int | None = None) -> int:
    """The limit in bytes: ``value``, else MARESIM_MEMORY_LIMIT (e.g. ``8GiB``), else DEFAULT_MEMORY_LIMIT."""
    if value is not None:
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise InputError([f"memory_limit = {value!r}: must be a whole number of bytes > 0"])
        return value
    text = os.environ.get(MEMORY_LIMIT_VARIABLE)
    if text is None:
        return DEFAULT_MEMORY_LIMIT
    match = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*(B|KiB|MiB|GiB|TiB)?\s*", text)
    limit = int(float(match.group(1)) * _UNITS[match.group(2) or ""]) if match else 0
    if limit <= 0:
        raise InputError([f"{MEMORY_LIMIT_VARIABLE} = {text!r}: must be a size > 0 in bytes, or with a unit "
                          f"B, KiB, MiB, GiB or TiB (for example 8GiB)"], source="environment")
    return limit


def bytes_text(size: float) -> str:
    """``size`` bytes for a person: 3.7 TiB, 512 MiB."""
    if not math.isfinite(size):
        return "more memory than a float can count"
    for unit in ("TiB", "GiB", "MiB", "KiB"):
        if size >= _UNITS[unit]:
            return f"{size / _UNITS[unit]:,.1f} {unit}"
    return f"{size:.0f} B"


#: Working copies of the log that writing a run's outputs holds at its peak (the Arrow table, the
#: Parquet writer's buffers, the summary's per-leg arrays, the figures): measured, `maresim run` peaked
#: at 4.5-5.5 times the flight's own allocation (one- and three-hour runs on fixes).
OUTPUT_COPIES = 4
#: The longest mission: a streamed run's memory does not grow with it, so this bounds its time and disk.
MAX_TIME = Range(0.0, 30 * 86400.0, "s", "30 days: 259 million ticks at 100 Hz, some 40 GB of log at every tick",
                 low_open=True)
#: Seconds of mission a streamed run holds in its log buffer (maresim.flight.mission_run flies a chunk at a
#: time and writes it out as a part of the log).
STREAM_CHUNK_SECONDS = 300.0


def memory_needed(mission: Mission, control_period: float, *, whole_log: bool = False
                  ) -> list[tuple[str, Any, str, float]]:
    """What a run allocates before it flies: (the mission key that drives it, its value, what, bytes),
    largest first.

    The log buffer (a row of its columns' floats per tick: the whole run with ``whole_log``, as ``fly`` and a
    Simulation hold it, else one chunk of STREAM_CHUNK_SECONDS, as a streamed run holds it) and the working
    copies its outputs take, the sensors' samples (maresim.sensing.table: a row per sample, one per tick of each
    instrument), the varying current's samples and the estimator's latency history. Sensor rates count up to the control rate (a higher one is refused on
    its own). Computed in floats, so that an absurd max_time gives an absurd figure, not an overflow.
    """
    from ..sim.tables import HISTORY_WIDTH, log_columns

    max_time = mission.max_time
    width = len(log_columns(mission.sensors, mission.waves))
    ratio = max_time / control_period
    ticks = float(draws.tick_count(max_time, control_period)) if ratio < 1e18 else ratio
    rows = ticks if whole_log else min(ticks, math.ceil(STREAM_CHUNK_SECONDS / control_period))
    held = "the log" if whole_log else "the log's chunk"
    parts = [("max_time", max_time, f"{held}: {rows:,.0f} rows of {width} columns, and {OUTPUT_COPIES} "
              "working copies of it while the outputs are written", (1 + OUTPUT_COPIES) * rows * width * 8)]
    sensors = mission.sensors
    if not sensors.instruments_exact:
        parts.append(("max_time", max_time, "the instruments' noise",
                      ticks * sum(SENSORS[code].configure(mission, max_time, control_period) is not None
                                  for code in READINGS) * SAMPLE_WIDTH * 8))
    if mission.current is not None and mission.current.variation is not None:
        parts.append(("max_time", max_time, "the varying current", (math.ceil(max_time) + 2.0) * CURRENT_WIDTH * 8))
    positioning = mission.positioning
    if isinstance(positioning, LblPositioning):
        pings = emission_times(positioning, max_time)[0].size
        parts.append(("positioning.ping_period", positioning.ping_period, f"{pings:,.0f} interrogations",
                      pings * (SAMPLE_WIDTH + PING_WIDTH) * 8.0))
    elif isinstance(positioning, UsblPositioning):
        pings = interrogation_times(positioning, max_time).size
        parts.append(("positioning.ping_period", positioning.ping_period, f"{pings:,.0f} interrogations",
                      pings * (SAMPLE_WIDTH + USBL_PING_WIDTH) * 8.0))
    elif positioning is not None:
        fixes = math.floor(max_time * min(positioning.rate_hz, 1.0 / control_period))
        parts.append(("positioning.rate_hz", positioning.rate_hz, f"{fixes:,.0f} fixes", fixes * SAMPLE_WIDTH * 8.0))
        latency = min(positioning.latency / control_period, ticks)
        parts.append(("positioning.latency", positioning.latency, "the estimator's latency history",
                      (round(latency) + 2.0) * HISTORY_WIDTH * 8))
    if sensors.velocity.enabled:
        rate = sensors.velocity.rate_hz
        samples = math.floor(max_time * min(rate, 1.0 / control_period))
        parts.append(("sensors.velocity.rate_hz", rate, f"{samples:,.0f} velocity samples",
                      samples * SAMPLE_WIDTH * 8.0))
    return sorted(parts, key=lambda part: -part[3])


def _memory_problem(mission: Mission, control_period: float, limit: int, *, whole_log: bool = False) -> str | None:
    parts = memory_needed(mission, control_period, whole_log=whole_log)
    total = sum(size for *_, size in parts)
    if total <= limit:
        return None
    key, value, what, _ = parts[0]
    flown = "flown in memory, the run" if whole_log else "the run"
    hint = "; or stream it to a folder: maresim run, maresim.api.run" if whole_log else ""
    return (f"{key} = {value!r}: {flown} would need {bytes_text(total)} of memory, mostly for {what} at a control "
            f"period of {control_period:g} s; the limit is {bytes_text(limit)} ({MEMORY_LIMIT_VARIABLE} raises it; "
            f"see docs/limits.md{hint})")


def check_whole_log_memory(loaded: LoadedMission, memory_limit: int | None = None) -> None:
    """Refuse (InputError) a flight that would hold the whole log in memory (``fly``, a Simulation) beyond
    the memory limit: a long mission streams instead (maresim.flight.mission_run.fly_to_folder)."""
    limit = resolve_memory_limit(memory_limit if memory_limit is not None else loaded.memory_limit)
    problem = _memory_problem(loaded.mission, loaded.gains.loop.control_period, limit, whole_log=True)
    if problem is not None:
        raise InputError([problem], source=str(loaded.path) if loaded.path is not None else None)


def _length_problems(data: dict[str, Any]) -> list[str]:
    """Lists longer than MAX_LIST_LENGTH, refused before their entries are validated one by one."""
    positioning = data.get("positioning")
    lists = {"legs": data.get("legs"), "faults": data.get("faults"),
             "positioning.outages": positioning.get("outages") if isinstance(positioning, dict) else None}
    return [f"{key}: {len(value):,} entries; at most {MAX_LIST_LENGTH:,} are accepted (see docs/limits.md)"
            for key, value in lists.items() if isinstance(value, (list, tuple)) and len(value) > MAX_LIST_LENGTH]


# --- loading ---------------------------------------------------------------------------------------


#: The role of the mission file among a mission's inputs (LoadedMission.inputs).
MISSION_INPUT = "mission"


@dataclasses.dataclass(frozen=True)
class InputFile:
    """A file a mission was made from: where it was, and what it held when the mission was loaded (so that
    a run's record of its inputs is what it read, however long it flies and whatever the file holds since).
    ``path`` is None for a record given in Python (a Vehicle, a Gains): ``content`` is then that record
    written as its file would be, every key (:func:`record_input`)."""

    path: Path | None
    content: bytes

    @classmethod
    def read(cls, path: Path) -> InputFile:
        try:
            return cls(Path(path), Path(path).read_bytes())
        except OSError as exc:
            raise InputError([f"could not be read again after it was validated: {exc.strerror or exc}"],
                             source=str(path)) from None

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.content).hexdigest()

    def data(self) -> dict[str, Any]:
        """The file's contents, as tomllib reads them."""
        return tomllib.loads(self.content.decode("utf-8"))


def toml_value(value: Any) -> Any:
    """A record's fields (dataclasses.asdict) as TOML can hold them: tables without their None (unset) keys,
    tuples as arrays."""
    if isinstance(value, dict):
        return {key: toml_value(item) for key, item in value.items() if item is not None}
    if isinstance(value, (list, tuple)):
        return [toml_value(item) for item in value]
    return value


#: The first line of the file of a record given in Python.
_RECORD_HEADER = "# A {kind} given in Python, as flown: every key (maresim {version}).\n"


def record_input(record: Vehicle | Gains) -> InputFile:
    """A Vehicle or Gains given in Python as the file it would have been read from: every key, floats as
    Python writes them (so that the file read back is the record, to the last bit), no path."""
    kind = "vehicle" if isinstance(record, Vehicle) else "gains file"
    text = _RECORD_HEADER.format(kind=kind, version=__version__) + tomli_w.dumps(toml_value(dataclasses.asdict(record)))
    return InputFile(None, text.encode("utf-8"))


#: How the mission record names a vehicle given in Python (its ``vehicle`` or ``[plant] vehicle`` key).
PYTHON_VEHICLE = "<{name}: a Vehicle given in Python>"
#: The roles of a mission's vehicle, gains and plant inputs (LoadedMission.inputs).
VEHICLE_INPUT, GAINS_INPUT, PLANT_INPUT = "vehicle", "gains", "plant vehicle"


@dataclasses.dataclass(frozen=True)
class LoadedMission:
    """A validated mission with the vehicles it flies and the controllers' gains.

    ``vehicle`` is the controllers' nominal model and ``gains`` its gains file; ``plant_vehicle`` is
    the water's truth (the ``[plant]`` vehicle, or the nominal one, scaled by ``[plant] scale``);
    ``thrust_scale`` is the factor the runner applies to every delivered thrust
    (``plant.scale.thrust``, 1 without a plant). ``path`` is the mission file as given (None for a
    mission built from a dict). ``inputs`` are the files it was made from, by role, as loaded: the
    mission file (when there is one), the vehicle file, its gains file and the plant's vehicle file when
    ``[plant]`` names one (a Vehicle or Gains given in Python as the file it would be, with no path).
    ``memory_limit`` is the limit it was loaded under (bytes), which a flight that holds the whole log
    checks again (check_whole_log_memory).
    """

    mission: Mission
    path: Path | None
    vehicle: Vehicle
    plant_vehicle: Vehicle
    thrust_scale: float
    gains: Gains
    inputs: dict[str, InputFile] = dataclasses.field(default_factory=dict)
    memory_limit: int | None = None


#: A vehicle as an input: a built-in name or a file's path, a Vehicle, or (internally) an input already read.
VehicleInput = typing.Union[str, os.PathLike, Vehicle, InputFile]
#: Gains as an input: a Gains record (the whole gains file), or {section: {key: value}} overrides.
GainsInput = typing.Union[Gains, typing.Mapping[str, Any]]


def load_mission(mission: str | os.PathLike[str] | typing.Mapping[str, Any], overrides: dict[str, Any] | None = None,
                 *, vehicle: VehicleInput | None = None, plant: VehicleInput | None = None,
                 gains: GainsInput | None = None, memory_limit: int | None = None) -> LoadedMission:
    """A validated mission: from a mission file's path (or a shipped mission's name, ``"paper/line"``; vehicle
    paths in it relative to its folder), or from a dict with the file's structure (relative vehicle paths
    from the working directory; its ``vehicle`` and ``plant.vehicle`` may be Vehicles).

    ``overrides`` maps key paths to values, e.g. ``{"seed": 3, "legs[1].horizontal.u": 0.75}``; each key
    must exist in the mission. ``vehicle`` replaces the mission's vehicle and ``plant`` its ``[plant]``
    vehicle (whose ``scale`` still applies): a built-in name, a vehicle file's path (from the working
    directory) or a :class:`~maresim.model.vehicle.Vehicle`. ``gains`` is either a
    :class:`~maresim.control.gains.Gains` (the whole gains file; the mission's ``[gains]`` still apply over
    it) or overrides ``{section: {key: value}}`` layered over the mission's ``[gains]``. A vehicle given
    here or as a Vehicle flies with those gains, else with the gains file beside its file, else with those
    of the built-in vehicle of its ``[vehicle] name`` ("MARES": mares.gains.toml); else it is refused.
    ``memory_limit`` (bytes) bounds the memory the run may ask for (default: MARESIM_MEMORY_LIMIT, else
    4 GiB). Bad input raises one InputError listing every problem, as ``maresim validate`` does.
    """
    from ..missions import resolve_mission

    given = dict(vehicle=vehicle, plant=plant, gains=gains, memory_limit=memory_limit)
    if isinstance(mission, (str, os.PathLike)):
        path = resolve_mission(mission)
        source = str(path)
        data = apply_overrides(read_toml(path, kind="mission file"), overrides, source=source)
        loaded = mission_from_dict(data, source=source, base_dir=path.parent, **given)
        return dataclasses.replace(loaded, path=path, inputs={MISSION_INPUT: InputFile.read(path), **loaded.inputs})
    if isinstance(mission, typing.Mapping):
        data = apply_overrides(dict(mission), overrides, source=DICT_SOURCE) if overrides else dict(mission)
        return mission_from_dict(data, source=DICT_SOURCE, base_dir=None, **given)
    raise InputError([f"mission = {describe_value(mission)}: must be the path of a mission file, a shipped "
                      f"mission's name or a dict with its structure"])


#: How a mission given as a dict is named in messages.
DICT_SOURCE = "mission (dict)"


def mission_from_dict(data: dict[str, Any], source: str, base_dir: Path | None, *,
                      vehicle: VehicleInput | None = None, plant: VehicleInput | None = None,
                      gains: GainsInput | InputFile | None = None, memory_limit: int | None = None) -> LoadedMission:
    """Validate a mission given as a nested dict; ``base_dir`` anchors relative vehicle paths.

    ``source`` names the mission in messages. With ``base_dir`` None, relative vehicle paths are
    taken from the working directory. ``vehicle``, ``plant``, ``gains`` and ``memory_limit`` as for
    :func:`load_mission` (``gains`` may also be the InputFile of a gains file already read).
    """
    limit = resolve_memory_limit(memory_limit)
    too_long = _length_problems(data) if isinstance(data, dict) else []
    if too_long:
        raise InputError(too_long, source=source)
    data, defaulted = with_defaults(data, source)
    data, chosen, outside = _given_vehicles(data, vehicle, plant)
    base_gains: Gains | InputFile | None = None
    if isinstance(gains, (Gains, InputFile)):
        base_gains = record_input(gains) if isinstance(gains, Gains) else gains
    elif gains is not None:
        try:
            data[GAINS_KEY] = merged_overrides(data.get(GAINS_KEY, {}), gains)
        except InputError as exc:
            raise InputError(exc.problems, source=source) from None
    try:
        mission = validate_mission(data, source)
    except InputError as exc:
        raise InputError(_from_defaults(exc.problems, defaulted), source=source) from None
    problems: list[str] = []
    vehicle_record, vehicle_input = _vehicle_for("vehicle", mission.vehicle, chosen.get(VEHICLE_INPUT), base_dir,
                                                 problems)
    gains_record, gains_input = None, None
    if vehicle_input is not None:
        gains_record, gains_input = _gains_for(mission.vehicle, vehicle_record, vehicle_input, base_gains, outside,
                                               mission.gains, problems)
    plant_record = mission.plant
    plant_base = vehicle_record
    inputs = {} if vehicle_input is None else {VEHICLE_INPUT: vehicle_input}
    if gains_input is not None:
        inputs[GAINS_INPUT] = gains_input
    if plant_record is not None and plant_record.vehicle is not None:
        plant_base, plant_input = _vehicle_for("plant.vehicle", plant_record.vehicle, chosen.get(PLANT_INPUT),
                                               base_dir, problems)
        if plant_input is not None:
            inputs[PLANT_INPUT] = plant_input
    problems.extend(mission_problems(mission, vehicle_record, gains_record))
    problems.append(MAX_TIME.problem("max_time", mission.max_time))
    if gains_record is not None:
        problems.append(_memory_problem(mission, gains_record.loop.control_period, limit))
    plant_vehicle = plant_base
    if plant_record is not None and plant_base is not None:
        try:
            plant_vehicle = scaled_vehicle(plant_base, plant_record.scale)
        except InputError as exc:
            problems.extend(f"plant.scale: the scaled plant breaks a vehicle rule: {p}" for p in exc.problems)
    problems = _from_defaults([problem for problem in problems if problem], defaulted)
    if problems:
        raise InputError(problems, source=source)
    assert vehicle_record is not None and plant_vehicle is not None and gains_record is not None
    return LoadedMission(
        mission=mission,
        path=None,
        vehicle=vehicle_record,
        plant_vehicle=plant_vehicle,
        thrust_scale=plant_record.scale.thrust if plant_record is not None else 1.0,
        gains=gains_record,
        inputs={role: given if isinstance(given, InputFile) else InputFile.read(given)
                for role, given in inputs.items()},
        memory_limit=limit,
    )


def _given_vehicles(data: Any, vehicle: VehicleInput | None, plant: VehicleInput | None
                    ) -> tuple[Any, dict[str, InputFile | Path], bool]:
    """``data`` with the vehicles given outside its file (the ``vehicle`` and ``plant`` arguments, and
    Vehicles in its ``vehicle`` and ``plant.vehicle``) put in: a name stays a name, a path becomes absolute
    (it is from the working directory), a Vehicle or an input already read is taken out of the data (the
    record then names it PYTHON_VEHICLE) and returned by role. The flag says whether the nominal vehicle was
    given outside a mission file (its gains may then come from a built-in of its name)."""
    if not isinstance(data, dict):
        return data, {}, False
    data = dict(data)
    plant_data = data.get("plant")
    if plant is not None:
        plant_data = {**(plant_data if isinstance(plant_data, dict) else {}), "vehicle": plant}
    if isinstance(plant_data, dict):
        data["plant"] = plant_data = dict(plant_data)
    outside = vehicle is not None
    if vehicle is not None:
        data["vehicle"] = vehicle
    chosen: dict[str, InputFile | Path] = {}
    for role, table in ((VEHICLE_INPUT, data), (PLANT_INPUT, plant_data if isinstance(plant_data, dict) else None)):
        if table is None:
            continue
        value = table.get("vehicle")
        argument = vehicle if role == VEHICLE_INPUT else plant
        if isinstance(value, (Vehicle, InputFile)):
            chosen[role] = record_input(value) if isinstance(value, Vehicle) else value
            if isinstance(value, Vehicle) or value.path is None:
                name = value.name if isinstance(value, Vehicle) else value.data()["vehicle"]["name"]
                table["vehicle"] = PYTHON_VEHICLE.format(name=name)
            else:
                table["vehicle"] = str(value.path)
            outside = outside or role == VEHICLE_INPUT
        elif value is argument and isinstance(value, (str, os.PathLike)):
            table["vehicle"] = (value if isinstance(value, str) and value in builtin_vehicles()
                                else str(Path(value).absolute()))
        elif value is argument and value is not None:
            raise InputError([f"{'vehicle' if role == VEHICLE_INPUT else 'plant'} = {describe_value(value)}: must be "
                              f"a built-in vehicle's name, a vehicle file's path or a maresim Vehicle "
                              f"(maresim.load_vehicle)"])
    return data, chosen, outside


def _vehicle_for(key: str, name: str, given: InputFile | None, base_dir: Path | None, problems: list[str]
                 ) -> tuple[Vehicle | None, InputFile | Path | None]:
    """Load the vehicle a mission names (or the one given, already read), and say where its file is; or add the
    reason to ``problems``."""
    if given is not None:
        where = f"the vehicle file {given.path}" if given.path is not None else "the Vehicle given in Python"
        try:
            return vehicle_from_dict(given.data(), source=str(given.path or name)), given
        except InputError as exc:
            problems.extend(f"{key} = {name!r}: {where} is invalid: {p}" for p in exc.problems)
            return None, None
    try:
        path = resolve_vehicle_path(name, relative_to=base_dir)
    except InputError as exc:
        looked = Path(name) if base_dir is None or Path(name).is_absolute() else base_dir / name
        problems.extend(f"{key}: {p} (looked for {looked})" for p in exc.problems)
        return None, None
    try:
        return load_vehicle(path), path
    except InputError as exc:
        problems.extend(f"{key} = {name!r}: the vehicle file {exc.source} is invalid: {p}" for p in exc.problems)
        return None, path


def builtin_named(name: str) -> Path | None:
    """The built-in vehicle file whose ``[vehicle] name`` is ``name``, or None."""
    for path in builtin_vehicles().values():
        if read_toml(path, kind="vehicle file")["vehicle"]["name"] == name:
            return path
    return None


def _gains_for(name: str, vehicle: Vehicle | None, vehicle_input: InputFile | Path, given: InputFile | None,
               outside: bool, overrides: dict[str, Any], problems: list[str]) -> tuple[Gains | None, InputFile | Path | None]:
    """The controllers' gains, with the mission's ``[gains]`` overrides applied, and their input: ``given``
    (a gains file already read, or a Gains given in Python), else the gains file beside the vehicle file,
    else, for a vehicle given outside a mission file, that of the built-in vehicle of its name; or add the
    reason they cannot be had to ``problems``."""
    vehicle_path = vehicle_input if isinstance(vehicle_input, Path) else vehicle_input.path
    beside = gains_path_for(vehicle_path) if vehicle_path is not None else None
    source: InputFile | Path | None = given
    if source is None and beside is not None and os.path.lexists(beside):
        source = beside
    if source is None and outside and vehicle is not None:
        builtin = builtin_named(vehicle.name)
        source = gains_path_for(builtin) if builtin is not None else None
    if source is None:
        if beside is not None and not outside:
            problems.append(f"vehicle = {name!r}: the controller gains file is missing: looked for {beside} (every "
                            f"vehicle file needs its <vehicle>.gains.toml beside it)")
        elif vehicle is not None:
            looked = f"no gains file beside it ({beside}) and " if beside is not None else ""
            problems.append(f"vehicle = {name!r}: {looked}no built-in vehicle is named {vehicle.name!r} ([vehicle] "
                            f"name), so its controller gains are not known: give them (gains=maresim.load_gains(FILE) "
                            f"in Python, or a <vehicle>.gains.toml beside the vehicle file)")
        return None, None
    try:
        if isinstance(source, Path):
            gains = load_gains(source)
        else:
            gains = validate_into(Gains, source.data(), source=str(source.path or "the Gains given in Python"))
            found = gains_problems(gains)
            if found:
                raise InputError(found, source=str(source.path or "the Gains given in Python"))
    except InputError as exc:
        problems.extend(f"vehicle = {name!r}: the gains file {exc.source} is invalid: {p}" for p in exc.problems)
        return None, None
    if overrides:
        try:
            gains = override_gains(gains, overrides)
        except InputError as exc:
            problems.extend(exc.problems)
            return None, None
    period = gains.loop.control_period
    try:
        PlantSettings.for_control_period(period)
    except InputError:
        where = (f"{GAINS_KEY}.loop.control_period" if "control_period" in overrides.get("loop", {})
                 else f"vehicle = {name!r}: the gains file {source} is invalid: loop.control_period")
        problems.append(f"{where} = {period!r}: must be a whole number of plant steps of {PLANT_STEP:g} s (or shorter "
                        f"than one step)")
        return None, None
    return gains, source


def revalidated(loaded: LoadedMission, data: dict[str, Any], source: str, *, vehicle: VehicleInput | None = None,
                plant: VehicleInput | None = None, gains: Gains | None = None) -> LoadedMission:
    """The mission ``data`` (``loaded``'s fields as a dict, changed) validated from scratch as ``loaded``
    was, on the vehicle, gains and plant files ``loaded`` read (their contents as read then, a Vehicle given
    in Python included) unless ``vehicle``, ``plant`` or ``gains`` replace them (as for :func:`load_mission`;
    a new vehicle brings its own gains), keeping its path."""
    base_dir = loaded.path.parent if loaded.path is not None else None
    data = dict(data)
    inputs = loaded.inputs
    if vehicle is None and VEHICLE_INPUT in inputs:
        data["vehicle"] = inputs[VEHICLE_INPUT]
    if plant is None and PLANT_INPUT in inputs and isinstance(data.get("plant"), dict):
        data["plant"] = {**data["plant"], "vehicle": inputs[PLANT_INPUT]}
    base_gains = gains if gains is not None else inputs.get(GAINS_INPUT) if vehicle is None else None
    again = mission_from_dict(data, source=source, base_dir=base_dir, vehicle=vehicle, plant=plant, gains=base_gains,
                              memory_limit=loaded.memory_limit)
    mission = again.mission
    if vehicle is None:  # the record names the vehicles as loaded did
        mission = dataclasses.replace(mission, vehicle=loaded.mission.vehicle)
    if plant is None and mission.plant is not None and loaded.mission.plant is not None:
        mission = dataclasses.replace(mission, plant=dataclasses.replace(mission.plant,
                                                                         vehicle=loaded.mission.plant.vehicle))
    kept = {MISSION_INPUT: inputs[MISSION_INPUT]} if MISSION_INPUT in inputs else {}
    return dataclasses.replace(again, mission=mission, path=loaded.path, inputs={**kept, **again.inputs})


def overridden(loaded: LoadedMission, *, seed: Any = None, gains: Any = None, vehicle: VehicleInput | None = None,
               plant: VehicleInput | None = None, source: str) -> LoadedMission:
    """``loaded`` with its seed replaced, ``gains`` (overrides, layered over its ``[gains]`` table, or a Gains
    replacing its gains file), ``vehicle`` and ``plant`` as for :func:`load_mission`, validated again
    (``source`` names the result in messages); None leaves each as it is."""
    data = dataclasses.asdict(loaded.mission)
    if seed is not None:
        data["seed"] = seed
    if gains is not None and not isinstance(gains, Gains):
        try:
            data[GAINS_KEY] = merged_overrides(data[GAINS_KEY], gains)
        except InputError as exc:
            raise InputError(exc.problems, source=source) from None
    return revalidated(loaded, data, source, vehicle=vehicle, plant=plant,
                       gains=gains if isinstance(gains, Gains) else None)


#: The mission's table of keys shared by legs: ``[defaults]`` with a ``vertical`` and a ``horizontal`` table.
DEFAULTS_KEY = "defaults"
DEFAULT_PARTS = {"vertical": VERTICAL, "horizontal": HORIZONTAL}


def with_defaults(data: Any, source: str) -> tuple[Any, dict[str, str]]:
    """``data`` with its ``[defaults]`` merged into the legs, and {leg key given a default: its defaults key}.

    ``[defaults] vertical = {...}`` and ``horizontal = {...}`` give values for keys of the legs' parts: a key
    goes into every leg's part whose mode has that key and that does not set it itself (the leg's own value
    wins). ``mode`` cannot be given, nor a key no mode of that part has; the defaults table is not part of
    the mission as flown (its values are in the legs).
    """
    if not isinstance(data, dict) or DEFAULTS_KEY not in data:
        return data, {}
    data = dict(data)
    defaults = data.pop(DEFAULTS_KEY)
    if not isinstance(defaults, dict):
        raise InputError([f"{DEFAULTS_KEY} = {describe_value(defaults)}: must be a table with a vertical and/or a "
                          f"horizontal table"], source=source)
    problems = [f"{DEFAULTS_KEY}.{part}: unknown key (allowed here: vertical, horizontal)" for part in defaults
                if part not in DEFAULT_PARTS]
    fields = {part: {field.name: {mode.name for mode in modes if field.name in
                                  {f.name for f in dataclasses.fields(mode.record)}}
                     for mode in modes for field in dataclasses.fields(mode.record)}
              for part, modes in DEFAULT_PARTS.items()}
    for part, values in defaults.items():
        if part not in DEFAULT_PARTS:
            continue
        if not isinstance(values, dict):
            problems.append(f"{DEFAULTS_KEY}.{part} = {describe_value(values)}: must be a table of keys of the legs' "
                            f"{part} parts")
            continue
        for key in values:
            if key == "mode":
                problems.append(f"{DEFAULTS_KEY}.{part}.mode: a mode cannot be a default (each leg names its own)")
            elif key not in fields[part]:
                problems.append(f"{DEFAULTS_KEY}.{part}.{key}: no {part} mode has this key (allowed: "
                                f"{', '.join(sorted(set(fields[part]) - {'mode'}))})")
    if problems:
        raise InputError(problems, source=source)
    legs = data.get("legs")
    defaulted: dict[str, str] = {}
    if isinstance(legs, list):
        data["legs"] = legs = [dict(leg) if isinstance(leg, dict) else leg for leg in legs]
        for index, leg in enumerate(legs):
            for part, values in defaults.items():
                given = leg.get(part) if isinstance(leg, dict) else None
                if not isinstance(given, dict) or not isinstance(values, dict):
                    continue
                merged = dict(given)
                for key, value in values.items():
                    if key not in merged and given.get("mode") in fields[part].get(key, ()):
                        merged[key] = value
                        defaulted[f"legs[{index}].{part}.{key}"] = f"{DEFAULTS_KEY}.{part}.{key}"
                leg[part] = merged
    return data, defaulted


def _from_defaults(problems: list[str], defaulted: dict[str, str]) -> list[str]:
    """``problems`` with those about a key that came from ``[defaults]`` saying so."""
    said = []
    for problem in problems:
        key = re.split(r"[ :=]", problem, maxsplit=1)[0]
        origin = defaulted.get(key)
        said.append(f"{problem} (the value of {origin})" if origin is not None else problem)
    return said


# --- the semantic rules ----------------------------------------------------------------------------

#: Plausible ranges of a mission's quantities (reasons in docs/limits.md), checked once the types pass.
CURRENT_SPEED = Range(0.0, 5.0, "m/s", "the strongest tidal currents reach about 5 m/s")
PITCH = Range(-(90.0 - PITCH_MARGIN_DEG), 90.0 - PITCH_MARGIN_DEG, "deg",
              f"the simulation stops within {PITCH_MARGIN_DEG:g} deg of +-90 deg, where the Euler angles are singular",
              low_open=True, high_open=True)
ROLL = Range(-180.0, 180.0, "deg", "one turn")
LATITUDE = Range(-90.0, 90.0, "deg", "from the south pole to the north pole")
LONGITUDE = Range(-180.0, 180.0, "deg", "once around the Earth, east positive")
START_SPEED = Range(-SPEED_LIMIT, SPEED_LIMIT, "m/s", "no AUV is faster through the water")
FIX_SIGMA = Range(0.0, 1000.0, "m", "acoustic positioning off by more than 1 km is no positioning")
OUTLIER_SIZE = Range(0.0, DISTANCE_LIMIT, "m", "within the 100 km of a mission", low_open=True)
MISSION_DISTANCE = Range(-DISTANCE_LIMIT, DISTANCE_LIMIT, "m", "within the 100 km of a mission")
BEACON_DEPTH = Range(-100.0, DEPTH_LIMIT, "m", "from a mast 100 m above the surface to the deepest ocean")
RANGE_LIMIT = Range(0.0, DISTANCE_LIMIT, "m", "within the 100 km of a mission", low_open=True)
SOUND_SPEED = Range(1300.0, 1800.0, "m/s", "the speed of sound in fresh and sea water, cold to hot")
TRANSCEIVER_SPEED = Range(0.0, 10.0, "m/s", "a survey ship tows or tracks at a few knots; 10 m/s is 19 knots")
ANGLE_SIGMA = Range(0.0, 30.0, "deg", "a USBL head off by more than 30 deg gives no fix")
SENSOR_ERRORS = (  # (key, plausible range) of each sensor's noise and bias
    ("sensors.depth.sigma", Range(0.0, 100.0, "m", "a depth gauge off by more than 100 m is broken")),
    ("sensors.depth.bias", Range(-100.0, 100.0, "m", "a depth gauge off by more than 100 m is broken")),
    ("sensors.attitude.sigma_deg", Range(0.0, 90.0, "deg", "an attitude off by more than 90 deg is no reading")),
    ("sensors.attitude.bias_deg", Range(-90.0, 90.0, "deg", "an attitude off by more than 90 deg is no reading")),
    ("sensors.rates.sigma_deg_s", Range(0.0, 180.0, "deg/s", "a gyro off by half a turn per second is broken")),
    ("sensors.rates.bias_deg_s", Range(-180.0, 180.0, "deg/s", "a gyro off by half a turn per second is broken")),
    ("sensors.velocity.sigma", Range(0.0, SPEED_LIMIT, "m/s", "noise above any AUV's speed")),
)


def _attribute(record: Any, dotted: str) -> Any:
    for name in dotted.split("."):
        record = getattr(record, name)
    return record


def mission_problems(mission: Mission, vehicle: Vehicle | None, gains: Gains | None = None) -> list[str]:
    """The rules the types cannot state. Without a vehicle (or its gains), the rules that need its limits
    (or the control period) are skipped."""
    problems: list[str | None] = []
    start = mission.start
    if vehicle is not None:
        problems.append(_depth_problem("start.position[2]", start.position[2], vehicle))
    problems.extend(COORDINATE.problem(f"start.position[{i}]", start.position[i]) for i in (0, 1))
    problems.append(ROLL.problem("start.attitude_deg[0]", start.attitude_deg[0]))
    problems.append(PITCH.problem("start.attitude_deg[1]", start.attitude_deg[1]))
    problems.append(HEADING.problem("start.attitude_deg[2]", start.attitude_deg[2]))
    problems.extend(START_SPEED.problem(f"start.velocity[{i}]", start.velocity[i]) for i in range(3))
    if mission.origin is not None:
        problems.append(LATITUDE.problem("origin.latitude", mission.origin.latitude))
        problems.append(LONGITUDE.problem("origin.longitude", mission.origin.longitude))
    if not mission.legs:
        problems.append("legs = []: must list at least one leg")
    for index, leg in enumerate(mission.legs):
        problems.extend(_leg_problems(f"legs[{index}]", leg, vehicle, gains))
    problems.extend(_environment_problems(mission, vehicle, gains))
    problems.extend(_requirement_problems(mission))
    problems.extend(wave_problems(mission.waves))
    return [problem for problem in problems if problem]


def _window_problem(key: str, start: float, end: float) -> str | None:
    if end <= start:
        return f"{key} = [{start!r}, {end!r}]: the end must come after the start"
    return None


def _sample_rate_problem(key: str, rate: float, gains: Gains | None) -> str | None:
    if gains is None:
        return None
    period = gains.loop.control_period
    return Range(0.0, 1.0 / period, "Hz", f"at most one sample per control period of {period:g} s",
                 low_open=True).problem(key, rate)


def log_every(rate_hz: float | None, control_period: float) -> int:
    """The log keeps every k-th control tick: k for ``[log] rate_hz`` (1 without one)."""
    return 1 if rate_hz is None else max(1, round(1.0 / (rate_hz * control_period)))


def _log_rate_problem(rate: float | None, gains: Gains | None) -> str | None:
    if rate is None or gains is None:
        return None
    period = gains.loop.control_period
    problem = _sample_rate_problem("log.rate_hz", rate, gains)
    every = 1.0 / (rate * period)
    if problem is None and abs(every - round(every)) > 1e-9 * every:
        problem = (f"log.rate_hz = {rate!r}: must divide the control rate of {1.0 / period:g} Hz (a row every k-th "
                   f"tick: {1.0 / period:g} Hz / k, e.g. {1.0 / (period * max(1, math.floor(every))):g} or "
                   f"{1.0 / (period * math.ceil(every)):g} Hz)")
    return problem


def _fix_problems(positioning: Positioning, max_time: float, gains: Gains | None) -> list[str | None]:
    """The position fixes' outliers, rate, error and latency."""
    problems: list[str | None] = []
    low, high = positioning.outlier_size
    if not 0.0 < low <= high:
        problems.append(f"positioning.outlier_size = [{low!r}, {high!r}]: must be [min, max] with 0 < min <= max (m)")
    else:
        problems.append(OUTLIER_SIZE.problem("positioning.outlier_size[1]", high))
    problems.append(_sample_rate_problem("positioning.rate_hz", positioning.rate_hz, gains))
    problems.append(FIX_SIGMA.problem("positioning.sigma", positioning.sigma))
    if positioning.latency >= max_time:
        problems.append(f"positioning.latency = {positioning.latency!r}: must be < max_time = {max_time!r} s "
                        f"(no fix would arrive before the end)")
    return problems


def _lbl_problems(positioning: LblPositioning, gains: Gains | None) -> list[str | None]:
    """The beacons (names unique, within the mission's distances and the ocean's depth), the ranges' error, the
    reflected paths, the ping period (at least a control period per interrogation), the sound speeds."""
    problems: list[str | None] = []
    names = [beacon.name for beacon in positioning.beacons]
    for index, beacon in enumerate(positioning.beacons):
        key = f"positioning.beacons[{index}]"
        if names.index(beacon.name) != index:
            problems.append(f"{key}.name = {beacon.name!r}: the name of positioning.beacons[{names.index(beacon.name)}]"
                            f" too; each beacon's name must be its own (ranges are logged by it)")
        x, y, z = beacon.position
        problems.append(MISSION_DISTANCE.problem(f"{key}.position[0]", x))
        problems.append(MISSION_DISTANCE.problem(f"{key}.position[1]", y))
        problems.append(BEACON_DEPTH.problem(f"{key}.position[2]", z))
        if beacon.turnaround >= positioning.ping_period:
            problems.append(f"{key}.turnaround = {beacon.turnaround!r}: must be < positioning.ping_period = "
                            f"{positioning.ping_period!r} s (a beacon replies within its ping cycle)")
    interrogations = len(positioning.beacons) if positioning.schedule == "sequential" else 1
    if gains is not None and positioning.ping_period / interrogations < gains.loop.control_period:
        problems.append(f"positioning.ping_period = {positioning.ping_period!r}: must be at least "
                        f"{interrogations * gains.loop.control_period:g} s (a control period of "
                        f"{gains.loop.control_period:g} s per interrogation, {interrogations} a cycle)")
    return problems + _acoustic_problems(positioning)


def _acoustic_problems(positioning: AcousticPositioning) -> list[str | None]:
    """What LBL and USBL share: the range's error, the largest range, the reflected paths, the sound speeds."""
    problems: list[str | None] = []
    problems.append(FIX_SIGMA.problem("positioning.range_sigma", positioning.range_sigma))
    problems.append(RANGE_LIMIT.problem("positioning.max_range", positioning.max_range))
    low, high = positioning.multipath.extra_path
    if not 0.0 < low <= high:
        problems.append(f"positioning.multipath.extra_path = [{low!r}, {high!r}]: must be [min, max] with "
                        f"0 < min <= max (m)")
    else:
        problems.append(OUTLIER_SIZE.problem("positioning.multipath.extra_path[1]", high))
    speeds = np.atleast_2d(np.asarray(positioning.sound_speed, dtype=float))[:, -1]
    for index, speed in enumerate(speeds):
        key = "positioning.sound_speed" + (f"[{index}][1]" if np.ndim(positioning.sound_speed) else "")
        problems.append(SOUND_SPEED.problem(key, float(speed)))
    if positioning.assumed_sound_speed is not None:
        problems.append(SOUND_SPEED.problem("positioning.assumed_sound_speed", positioning.assumed_sound_speed))
    return problems


def _usbl_problems(positioning: UsblPositioning, max_time: float, gains: Gains | None) -> list[str | None]:
    """The transceiver (within the mission's distances, from a mast to the deepest ocean, slower than a ship),
    the angles' errors, the ping period (at least a control period, longer than a round trip at the largest range:
    a transceiver waits for the reply before it interrogates again), the turnaround and the delay."""
    problems: list[str | None] = []
    x, y, z = positioning.transceiver.position
    problems.append(MISSION_DISTANCE.problem("positioning.transceiver.position[0]", x))
    problems.append(MISSION_DISTANCE.problem("positioning.transceiver.position[1]", y))
    problems.append(BEACON_DEPTH.problem("positioning.transceiver.position[2]", z))
    speed = math.hypot(*positioning.transceiver.velocity)
    if speed not in TRANSCEIVER_SPEED:
        problems.append(f"positioning.transceiver.velocity = {list(positioning.transceiver.velocity)}: its speed "
                        f"{speed:.6g} m/s must be in {TRANSCEIVER_SPEED} ({TRANSCEIVER_SPEED.why})")
    problems.append(ANGLE_SIGMA.problem("positioning.bearing_sigma_deg", positioning.bearing_sigma_deg))
    problems.append(ANGLE_SIGMA.problem("positioning.elevation_sigma_deg", positioning.elevation_sigma_deg))
    round_trip = 2.0 * positioning.max_range / _slowest_sound(positioning) + positioning.turnaround
    if positioning.ping_period <= round_trip:
        problems.append(f"positioning.ping_period = {positioning.ping_period!r}: must be longer than the round trip "
                        f"to positioning.max_range = {positioning.max_range!r} m and back, {round_trip:.4g} s "
                        f"(with the turnaround; a transceiver listens for one reply at a time)")
    elif gains is not None and positioning.ping_period < gains.loop.control_period:
        problems.append(f"positioning.ping_period = {positioning.ping_period!r}: must be at least a control period "
                        f"of {gains.loop.control_period:g} s")
    if positioning.delay >= max_time:
        problems.append(f"positioning.delay = {positioning.delay!r}: must be < max_time = {max_time!r} s (no fix "
                        f"would arrive before the end)")
    return problems + _acoustic_problems(positioning)


def _slowest_sound(positioning: AcousticPositioning) -> float:
    """The slowest speed of sound in the water of ``positioning`` (m/s)."""
    return float(np.min(np.atleast_2d(np.asarray(positioning.sound_speed, dtype=float))[:, -1]))


def _environment_problems(mission: Mission, vehicle: Vehicle | None, gains: Gains | None) -> list[str | None]:
    """The current, positioning windows, rates and errors, the sensors, the safety depth, and faults within
    the mission.

    A window or a fault must begin within the mission (at or after 0 s, before ``max_time``); a
    window may run past ``max_time``.
    """
    problems: list[str | None] = []
    max_time = mission.max_time
    current = mission.current
    if current is not None:
        speed = math.hypot(*current.velocity)
        if speed not in CURRENT_SPEED:
            problems.append(f"current.velocity = {list(current.velocity)}: its speed {speed:.6g} m/s must be in "
                            f"{CURRENT_SPEED} ({CURRENT_SPEED.why})")
        if current.variation is not None:
            problems.append(CURRENT_SPEED.problem("current.variation.speed_sigma", current.variation.speed_sigma))
            problems.append(Range(0.0, 180.0, "deg", "at most half a turn").problem(
                "current.variation.direction_sigma_deg", current.variation.direction_sigma_deg))
    positioning = mission.positioning
    if positioning is not None:
        for index, (start, end) in enumerate(positioning.outages):
            key = f"positioning.outages[{index}]"
            problems.append(_window_problem(key, start, end))
            if start < 0.0:
                problems.append(f"{key} = [{start!r}, {end!r}]: must start at 0 s or later")
            elif start >= max_time:
                problems.append(f"{key} = [{start!r}, {end!r}]: must start before max_time = {max_time!r} s")
        takes, measurements = TAKES[mission.estimator_kind], MEASUREMENT_KINDS[positioning.kind]
        if takes and measurements not in takes:
            problems.append(f"estimator.kind = {mission.estimator_kind!r}: takes {' and '.join(takes)}, not the "
                            f"{measurements} of [positioning] kind = {positioning.kind!r} (estimators that take them: "
                            f"{', '.join(name for name, kinds in TAKES.items() if measurements in kinds)})")
        if isinstance(positioning, LblPositioning):
            problems.extend(_lbl_problems(positioning, gains))
        elif isinstance(positioning, UsblPositioning):
            problems.extend(_usbl_problems(positioning, max_time, gains))
        else:
            problems.extend(_fix_problems(positioning, max_time, gains))
    problems.append(_sample_rate_problem("sensors.velocity.rate_hz", mission.sensors.velocity.rate_hz, gains))
    problems.append(_log_rate_problem(mission.log.rate_hz, gains))
    problems.extend(allowed.problem(key, _attribute(mission, key)) for key, allowed in SENSOR_ERRORS)
    max_depth = mission.safety.max_depth
    if vehicle is not None and max_depth is not None and max_depth > vehicle.limits.rated_depth:
        problems.append(f"safety.max_depth = {max_depth!r}: must be in (0, {vehicle.limits.rated_depth:g}] m "
                        f"(up to the rated depth of {vehicle.name})")
    for index, fault in enumerate(mission.faults):
        key = f"faults[{index}]"
        if fault.kind == "positioning_outage":
            # A fault is a table with start and end keys, not a [start, end] list: name the key.
            if fault.end <= fault.start:
                problems.append(f"{key}.end = {fault.end!r}: must be > start = {fault.start!r} s")
            if fault.start >= max_time:
                problems.append(f"{key}.start = {fault.start!r}: must be < max_time = {max_time!r} s")
            if positioning is None:
                problems.append(f"{key}.kind = 'positioning_outage': the mission has no [positioning] section")
        elif fault.time >= max_time:
            problems.append(f"{key}.time = {fault.time!r}: must be < max_time = {max_time!r} s")
    return problems


def _depth_problem(key: str, depth: float, vehicle: Vehicle) -> str | None:
    rated = vehicle.limits.rated_depth
    if 0.0 <= depth <= rated:
        return None
    return (
        f"{key} = {depth!r}: must be in [0, {rated:g}] m "
        f"(from the surface to the rated depth of {vehicle.name})"
    )


def _point_problems(key: str, point: tuple[float, ...]) -> list[str | None]:
    return [COORDINATE.problem(f"{key}[{i}]", value) for i, value in enumerate(point)]


def _leg_problems(key: str, leg: Leg, vehicle: Vehicle | None, gains: Gains | None = None) -> list[str | None]:
    problems: list[str | None] = []
    vertical, horizontal, until = leg.vertical, leg.horizontal, leg.until
    top = vehicle.limits.top_speed if vehicle is not None else None
    if vertical is not None:
        if vertical.mode == "depth" and vehicle is not None:
            problems.append(_depth_problem(f"{key}.vertical.depth", vertical.depth, vehicle))
        if vertical.mode in ("heave", "depth", "pitch"):
            problems.append(PITCH.problem(f"{key}.vertical.pitch_deg", vertical.pitch_deg))
        if vertical.mode in ("heave", "velocity") and top is not None and abs(vertical.w) > top:
            problems.append(f"{key}.vertical.w = {vertical.w!r}: must be in [-{top:g}, {top:g}] m/s "
                            f"(|w| up to the top speed of {vehicle.name})")
        if vertical.mode == "velocity":
            problems.append(TURN_RATE.problem(f"{key}.vertical.q", vertical.q))
    mode = horizontal.mode if horizontal is not None else None
    if horizontal is not None and vehicle is not None:
        if mode == "heading" and not 0.0 <= horizontal.u <= top:
            # a heading held at 0 m/s turns on the spot (the holds of vehicle mode: maresim.link.vehicle)
            problems.append(f"{key}.horizontal.u = {horizontal.u!r}: must be in [0, {top:g}] m/s (up to the top "
                            f"speed of {vehicle.name}; 0 turns on the spot)")
        elif mode in GUIDED_MODES and mode != "heading" and not 0.0 < horizontal.u <= top:
            problems.append(
                f"{key}.horizontal.u = {horizontal.u!r}: must be in (0, {top:g}] m/s "
                f"(above 0, up to the top speed of {vehicle.name})"
            )
        if mode == "velocity" and abs(horizontal.u) > top:
            problems.append(
                f"{key}.horizontal.u = {horizontal.u!r}: must be in [-{top:g}, {top:g}] m/s "
                f"(|u| up to the top speed of {vehicle.name})"
            )
    # The rules of a mode's geometry, by the fields its record has (a new mode with a start and an end is
    # checked as a line is).
    fields = {field.name for field in dataclasses.fields(horizontal)} if horizontal is not None else set()
    part_key = f"{key}.horizontal"
    for point in ("start", "end", "center", "target", "origin"):
        if point in fields:
            problems.extend(_point_problems(f"{part_key}.{point}", getattr(horizontal, point)))
    if {"start", "end"} <= fields:
        length = math.dist(horizontal.start, horizontal.end)
        if length < LINE_LENGTH:
            problems.append(
                f"{part_key}.end = {list(horizontal.end)}: must be at least {LINE_LENGTH:g} m from start = "
                f"{list(horizontal.start)} (a line needs two distinct points; this one is {length:g} m long)"
            )
    if horizontal is not None:  # the plausible ranges each mode declares for its fields
        for field, allowed in HORIZONTAL_BY_NAME[mode].ranges.items():
            problems.append(allowed.problem(f"{part_key}.{field}", getattr(horizontal, field)))
    # The rules a mode declares itself (a path's points, the rows' turns, the yo-yo's bounds).
    for part, found in (("vertical", vertical and VERTICAL_BY_NAME[vertical.mode]),
                        ("horizontal", horizontal and HORIZONTAL_BY_NAME[mode])):
        if found and found.problems is not None:
            problems.extend(found.problems(f"{key}.{part}", getattr(leg, part), vehicle, gains))
    if until.depth is not None and vehicle is not None:
        problems.append(_depth_problem(f"{key}.until.depth", until.depth, vehicle))
    this_mode = f"this leg's is {mode!r}" if mode is not None else "this leg has none"
    if until.arrived is not None and mode not in ARRIVING_MODES:
        problems.append(
            f"{key}.until.arrived = {until.arrived!r}: only for a leg whose horizontal mode is "
            f"{_quoted(ARRIVING_MODES, ' or ')} ({this_mode})"
        )
    if until.laps is not None and mode not in LAPPING_MODES:
        problems.append(
            f"{key}.until.laps = {until.laps!r}: only for a leg whose horizontal mode is "
            f"{_quoted(LAPPING_MODES, ' or ')} ({this_mode})"
        )
    return problems


# --- the types, with messages that name the key as the file writes it -----------------------------


def validate_mission(data: dict[str, Any], source: str) -> Mission:
    """Validate the types of a mission dict; every problem is listed in one :class:`InputError`."""
    try:
        return TypeAdapter(Mission).validate_python(data)
    except ValidationError as exc:
        problems = [_mission_error(error) for error in exc.errors(include_url=False)]
        raise InputError(problems, source=source) from None


def _records_in(annotation: Any) -> list[type]:
    """The record types an annotation admits, through Annotated, Optional, unions and tuple[X, ...]."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _records_in(typing.get_args(annotation)[0])
    if origin in (typing.Union, UnionType, tuple, list):
        return [record for arg in typing.get_args(annotation) for record in _records_in(arg)]
    return [annotation] if dataclasses.is_dataclass(annotation) else []


#: The keys that tell the records of a union apart: ``mode`` for leg parts, ``kind`` for faults.
TAG_KEYS = ("mode", "kind")


def _tag_key(records: typing.Iterable[type]) -> str:
    for record in records:
        names = {f.name for f in dataclasses.fields(record)}
        for tag_key in TAG_KEYS:
            if tag_key in names:
                return tag_key
    return "mode"


def _tag(record: type) -> str | None:
    fields = {f.name: f for f in dataclasses.fields(record)}
    for tag_key in TAG_KEYS:
        if tag_key in fields:
            return fields[tag_key].default
    return None


def _follow(loc: tuple[Any, ...]) -> tuple[list[Any], list[type]]:
    """Walk a pydantic error location from Mission: the key path without union tags, and the records there.

    Pydantic puts the tag of a discriminated union into the location (``legs.0.vertical.depth.depth``
    for the field ``depth`` of a depth-mode vertical part); the file has no such level.
    """
    records: list[type] = [Mission]
    key: list[Any] = []
    for part in loc:
        if isinstance(part, int):
            key.append(part)
            continue
        if len(records) > 1:
            chosen = [record for record in records if _tag(record) == part]
            if chosen:
                records = chosen
                continue
        key.append(part)
        if len(records) == 1 and part in {f.name for f in dataclasses.fields(records[0])}:
            records = _records_in(typing.get_type_hints(records[0], include_extras=True)[part])
        else:
            records = []
    return key, records


def _quoted(names: typing.Iterable[str], separator: str = ", ") -> str:
    return separator.join(repr(name) for name in names)


def _mission_error(error: dict[str, Any]) -> str:
    loc = tuple(error["loc"])
    kind = error["type"]
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        parent_key, records = _follow(loc[:-1])
        key = format_key_path([*parent_key, loc[-1]])
        if len(records) == 1:
            return f"{key}: unknown key (allowed here: {', '.join(f.name for f in dataclasses.fields(records[0]))})"
        return f"{key}: unknown key"
    key_parts, records = _follow(loc)
    key = format_key_path(key_parts)
    modes = _quoted(tag for tag in map(_tag, records) if tag is not None)
    tag_key = _tag_key(records)
    if kind == "union_tag_invalid":
        given = error["input"].get(tag_key) if isinstance(error.get("input"), dict) else error.get("input")
        return f"{key}.{tag_key} = {describe_value(given)}: must be one of {modes}"
    if kind == "union_tag_not_found":
        return f"{key}.{tag_key}: missing (required: one of {modes})"
    if kind == "model_attributes_type":
        return f"{key} = {describe_value(error.get('input'))}: must be a table"
    return describe_error({**error, "loc": tuple(key_parts)}, Mission)
