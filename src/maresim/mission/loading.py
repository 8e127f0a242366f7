"""Reading mission files: TOML, overrides, types, the rules that need the vehicle, and the two vehicles.

:func:`load_mission` reads a file; :func:`mission_from_dict` takes its contents as a dict. Both give
a :class:`LoadedMission` with the controllers' nominal vehicle and the plant's vehicle (perturbed by
``[plant]``), or raise one :class:`~maresim.errors.InputError` listing every problem found, each as
``key.path = value: rule``. Checking happens in two passes: the types first (unknown keys, wrong
types, missing fields, fixed bounds); if they pass, the vehicles are loaded and the rules that need
them, or look across fields, are checked together.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from types import UnionType
from typing import Annotated, Any

from pydantic import TypeAdapter, ValidationError

from ..errors import InputError, describe_value
from ..model.perturbation import scaled_vehicle
from ..model.vehicle import Vehicle
from ..model.vehicle_file import load_vehicle, resolve_vehicle_path
from ..validation import describe_error, apply_overrides, format_key_path, read_toml
from .schema import REQUIREMENT_METRICS, Leg, Mission

#: Horizontal modes that fly at a commanded forward speed u in (0, top speed].
GUIDED_MODES = ("heading", "line", "circle", "goto")
#: Horizontal modes whose leg can end with ``until.arrived``.
ARRIVING_MODES = ("line", "goto")


@dataclasses.dataclass(frozen=True)
class LoadedMission:
    """A validated mission with the vehicles it flies.

    ``vehicle`` is the controllers' nominal model; ``plant_vehicle`` is the water's truth (the
    ``[plant]`` vehicle, or the nominal one, scaled by ``[plant] scale``); ``thrust_scale`` is the
    factor the runner applies to every delivered thrust (``plant.scale.thrust``, 1 without a plant).
    ``path`` is the mission file as given (None for a mission built from a dict).
    """

    mission: Mission
    path: Path | None
    vehicle: Vehicle
    plant_vehicle: Vehicle
    thrust_scale: float


def load_mission(path: str | Path, overrides: dict[str, Any] | None = None) -> LoadedMission:
    """Read, override and validate a mission file; vehicle paths in it are relative to its folder.

    ``overrides`` maps key paths to values, e.g. ``{"seed": 3, "legs[1].horizontal.u": 0.75}``;
    each key must exist in the file.
    """
    path = Path(path)
    source = str(path)
    data = apply_overrides(read_toml(path, kind="mission file"), overrides, source=source)
    loaded = mission_from_dict(data, source=source, base_dir=path.parent)
    return dataclasses.replace(loaded, path=path)


def mission_from_dict(data: dict[str, Any], source: str, base_dir: Path | None) -> LoadedMission:
    """Validate a mission given as a nested dict; ``base_dir`` anchors relative vehicle paths.

    ``source`` names the mission in messages. With ``base_dir`` None, relative vehicle paths are
    taken from the working directory.
    """
    mission = validate_mission(data, source)
    problems: list[str] = []
    vehicle = _vehicle_for("vehicle", mission.vehicle, base_dir, problems)
    plant = mission.plant
    plant_base = vehicle
    if plant is not None and plant.vehicle is not None:
        plant_base = _vehicle_for("plant.vehicle", plant.vehicle, base_dir, problems)
    problems.extend(mission_problems(mission, vehicle))
    plant_vehicle = plant_base
    if plant is not None and plant_base is not None:
        try:
            plant_vehicle = scaled_vehicle(plant_base, plant.scale)
        except InputError as exc:
            problems.extend(f"plant.scale: the scaled plant breaks a vehicle rule: {p}" for p in exc.problems)
    if problems:
        raise InputError(problems, source=source)
    assert vehicle is not None and plant_vehicle is not None
    return LoadedMission(
        mission=mission,
        path=None,
        vehicle=vehicle,
        plant_vehicle=plant_vehicle,
        thrust_scale=plant.scale.thrust if plant is not None else 1.0,
    )


def _vehicle_for(key: str, name: str, base_dir: Path | None, problems: list[str]) -> Vehicle | None:
    """Load the vehicle a mission names, or add the reason it cannot be loaded to ``problems``."""
    try:
        resolve_vehicle_path(name, relative_to=base_dir)
    except InputError as exc:
        looked = Path(name) if base_dir is None or Path(name).is_absolute() else base_dir / name
        problems.extend(f"{key}: {p} (looked for {looked})" for p in exc.problems)
        return None
    try:
        return load_vehicle(name, relative_to=base_dir)
    except InputError as exc:
        problems.extend(f"{key} = {name!r}: the vehicle file {exc.source} is invalid: {p}" for p in exc.problems)
        return None


# --- the semantic rules ----------------------------------------------------------------------------


def mission_problems(mission: Mission, vehicle: Vehicle | None) -> list[str]:
    """The rules the types cannot state. Without a vehicle, the rules that need its limits are skipped."""
    problems: list[str | None] = []
    if vehicle is not None:
        problems.append(_depth_problem("start.position[2]", mission.start.position[2], vehicle))
    problems.append(_pitch_problem("start.attitude_deg[1]", mission.start.attitude_deg[1]))
    if not mission.legs:
        problems.append("legs = []: must list at least one leg")
    for index, leg in enumerate(mission.legs):
        problems.extend(_leg_problems(f"legs[{index}]", leg, vehicle))
    problems.extend(_environment_problems(mission, vehicle))
    for name, bound in mission.requirements.items():
        if name not in REQUIREMENT_METRICS:
            problems.append(f"requirements.{name} = {bound!r}: unknown figure; allowed: {', '.join(REQUIREMENT_METRICS)}")
    return [problem for problem in problems if problem]


def _window_problem(key: str, start: float, end: float) -> str | None:
    if end <= start:
        return f"{key} = [{start!r}, {end!r}]: the end must come after the start"
    return None


def _environment_problems(mission: Mission, vehicle: Vehicle | None) -> list[str | None]:
    """Positioning windows and outlier sizes, the safety depth, and faults within the mission.

    A window or a fault must begin within the mission (at or after 0 s, before ``max_time``); a
    window may run past ``max_time``.
    """
    problems: list[str | None] = []
    max_time = mission.max_time
    positioning = mission.positioning
    if positioning is not None:
        for index, (start, end) in enumerate(positioning.outages):
            key = f"positioning.outages[{index}]"
            problems.append(_window_problem(key, start, end))
            if start < 0.0:
                problems.append(f"{key} = [{start!r}, {end!r}]: must start at 0 s or later")
            elif start >= max_time:
                problems.append(f"{key} = [{start!r}, {end!r}]: must start before max_time = {max_time!r} s")
        low, high = positioning.outlier_size
        if not 0.0 < low <= high:
            problems.append(f"positioning.outlier_size = [{low!r}, {high!r}]: must be [min, max] with 0 < min <= max (m)")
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


def _pitch_problem(key: str, pitch_deg: float) -> str | None:
    if -90.0 < pitch_deg < 90.0:
        return None
    return f"{key} = {pitch_deg!r}: must be in (-90, 90) deg (the Euler angles are singular at +-90 deg)"


def _leg_problems(key: str, leg: Leg, vehicle: Vehicle | None) -> list[str | None]:
    problems: list[str | None] = []
    vertical, horizontal, until = leg.vertical, leg.horizontal, leg.until
    if vertical is not None:
        if vertical.mode == "depth" and vehicle is not None:
            problems.append(_depth_problem(f"{key}.vertical.depth", vertical.depth, vehicle))
        if vertical.mode in ("heave", "depth", "pitch"):
            problems.append(_pitch_problem(f"{key}.vertical.pitch_deg", vertical.pitch_deg))
    mode = horizontal.mode if horizontal is not None else None
    if horizontal is not None and vehicle is not None:
        top = vehicle.limits.top_speed
        if mode in GUIDED_MODES and not 0.0 < horizontal.u <= top:
            problems.append(
                f"{key}.horizontal.u = {horizontal.u!r}: must be in (0, {top:g}] m/s "
                f"(above 0, up to the top speed of {vehicle.name})"
            )
        if mode == "velocity" and abs(horizontal.u) > top:
            problems.append(
                f"{key}.horizontal.u = {horizontal.u!r}: must be in [-{top:g}, {top:g}] m/s "
                f"(|u| up to the top speed of {vehicle.name})"
            )
    if mode == "line" and horizontal.start == horizontal.end:
        problems.append(
            f"{key}.horizontal.end = {list(horizontal.end)}: must differ from start "
            f"(a line needs two distinct points)"
        )
    if until.depth is not None and vehicle is not None:
        problems.append(_depth_problem(f"{key}.until.depth", until.depth, vehicle))
    this_mode = f"this leg's is {mode!r}" if mode is not None else "this leg has none"
    if until.arrived is not None and mode not in ARRIVING_MODES:
        problems.append(
            f"{key}.until.arrived = {until.arrived!r}: only for a leg whose horizontal mode is "
            f"'line' or 'goto' ({this_mode})"
        )
    if until.laps is not None and mode != "circle":
        problems.append(
            f"{key}.until.laps = {until.laps!r}: only for a leg whose horizontal mode is 'circle' ({this_mode})"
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


def _quoted(names: typing.Iterable[str]) -> str:
    return ", ".join(repr(name) for name in names)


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
