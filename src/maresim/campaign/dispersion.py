"""Dispersion files of Monte Carlo campaigns: the format, its checks, drawing values and applying them.

A dispersion file (TOML, see ``docs/campaigns.md``) has one table, ``[parameters]``, whose keys are
parameter paths and whose values are distributions::

    [parameters]
    "current.speed" = { distribution = "uniform", low = 0.0, high = 0.3 }
    "plant.damping.quadratic.X_uu" = { distribution = "normal", mean = 1.0, std = 0.1 }
    "thrusters.port.efficiency" = { distribution = "choice", values = [1.0, 0.5], weights = [0.9, 0.1] }
    "gains.line.K_pd" = { distribution = "uniform", low = 0.5, high = 1.5 }
    "current.speed" = { distribution = "grid", low = 0.0, high = 0.4, count = 9 }

A ``grid`` parameter is not drawn: the sweep flies the Cartesian product of the grid parameters (in
file order, the last one varying fastest), ``--runs`` runs per grid point, the others drawn per run.

The life of a dispersion in a sweep:

1. :func:`load_dispersion` (or :func:`dispersion_from_dict`) checks everything the file alone can
   tell: the paths, the distributions and their fields, and that every value a distribution can
   give lies in the range its parameter allows. Every problem is listed in one
   :class:`~maresim.errors.InputError`, each as ``key = value: rule``, as for mission files.
2. :func:`check_against` checks what needs the mission: positioning parameters need a
   ``[positioning]`` section, plant parameters need their key in the plant's vehicle file.
3. :func:`draw` draws one value per parameter, in file order, from the generator it is given.
4. :func:`apply` gives a new :class:`~maresim.mission.loading.LoadedMission` with those values,
   validated again from scratch (a drawn value that breaks a rule is an InputError naming it).

Nothing is clipped or corrected: a value outside its range is an error, never moved inside it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import tomli_w
from pydantic import BeforeValidator, Field
from pydantic.dataclasses import dataclass as record_dataclass

from ..control.gains import GAINS_KEY, scalar_gains
from ..errors import InputError, describe_value
from ..mission.loading import PLANT_INPUT, InputFile, LoadedMission, revalidated
from ..model.perturbation import scaled_vehicle
from ..model.vehicle import THRUSTER_NAMES, AddedMass, BodyLift, LinearDamping, QuadraticDamping
from ..model.vehicle_file import resolve_vehicle_path, vehicle_from_dict
from ..validation import (
    RECORD_CONFIG,
    Real,
    apply_overrides,
    format_key_path,
    parse_key_path,
    read_toml,
    validate_into,
)

__all__ = [
    "Choice", "Dispersion", "Distribution", "Grid", "Normal", "PARAMETER_FORMS", "Uniform", "WEIGHT_TOLERANCE",
    "apply", "check_against", "column_name", "dispersion_from_dict", "draw", "example_path", "load_dispersion",
]

#: The weights of a choice must sum to 1 within this.
WEIGHT_TOLERANCE = 1e-9
#: A relative factor drawn from a normal distribution needs mean - NORMAL_MARGIN * std > 0.
NORMAL_MARGIN = 6.0

_record = record_dataclass(frozen=True, slots=True, kw_only=True, config=RECORD_CONFIG)


# --- the distributions -----------------------------------------------------------------------------


def _number_list(value: Any) -> Any:
    if not isinstance(value, (list, tuple)):
        raise ValueError("must be a list of numbers")
    if not value:
        raise ValueError("must list at least one value")
    return value


NumberList = Annotated[tuple[Real, ...], BeforeValidator(_number_list)]


@_record
class Uniform:
    """Uniform on [low, high) (a single value when low = high)."""

    distribution: Literal["uniform"] = "uniform"
    low: Real
    high: Real


@_record
class Normal:
    """Gaussian with mean ``mean`` and standard deviation ``std`` (std = 0 gives the mean)."""

    distribution: Literal["normal"] = "normal"
    mean: Real
    std: Annotated[Real, Field(ge=0)]


@_record
class Choice:
    """One of ``values``; with ``weights`` (one per value, >= 0, summing to 1), with those chances."""

    distribution: Literal["choice"] = "choice"
    values: NumberList
    weights: NumberList | None = None


@_record
class Grid:
    """Not drawn: every one of ``values``, or of ``count`` values evenly spaced over [low, high], in turn."""

    distribution: Literal["grid"] = "grid"
    values: NumberList | None = None
    low: Real | None = None
    high: Real | None = None
    count: Annotated[int, Field(ge=1)] | None = None

    @property
    def points(self) -> tuple[float, ...]:
        if self.values is not None:
            return tuple(float(value) for value in self.values)
        return tuple(float(value) for value in np.linspace(self.low, self.high, self.count))


Distribution = Union[Uniform, Normal, Choice, Grid]
DISTRIBUTIONS: dict[str, type] = {"uniform": Uniform, "normal": Normal, "choice": Choice, "grid": Grid}


@dataclasses.dataclass(frozen=True)
class Dispersion:
    """A validated dispersion file: ``(path, distribution)`` pairs in file order; ``source`` names the file."""

    source: str
    parameters: tuple[tuple[str, Distribution], ...]

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(path for path, _ in self.parameters)

    @property
    def grid(self) -> tuple[tuple[str, tuple[float, ...]], ...]:
        """The grid parameters and their points, in file order."""
        return tuple((path, distribution.points) for path, distribution in self.parameters
                     if isinstance(distribution, Grid))

    @property
    def grid_size(self) -> int:
        """How many points the grid has (1 without grid parameters)."""
        return math.prod(len(points) for _, points in self.grid)

    def grid_point(self, number: int) -> dict[str, float]:
        """The values of grid point ``number`` (row-major over the grid, the last parameter fastest)."""
        grid = self.grid
        indices = np.unravel_index(number, tuple(len(points) for _, points in grid)) if grid else ()
        return {path: points[int(index)] for (path, points), index in zip(grid, indices)}


# --- the parameters --------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Range:
    """Where a parameter's values must lie, and why; ``relative`` for factors on plant coefficients."""

    low: float = -math.inf
    high: float = math.inf
    low_closed: bool = True
    high_closed: bool = True
    unit: str = ""
    why: str = ""
    relative: bool = False

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.low) or math.isfinite(self.high)

    def contains(self, value: float) -> bool:
        above = value >= self.low if self.low_closed else value > self.low
        below = value <= self.high if self.high_closed else value < self.high
        return above and below

    def text(self) -> str:
        opening = "[" if self.low_closed and math.isfinite(self.low) else "("
        closing = "]" if self.high_closed and math.isfinite(self.high) else ")"
        interval = f"{opening}{self.low:g}, {self.high:g}{closing}"
        return interval + (f" {self.unit}" if self.unit else "")

    def rule(self, path: str) -> str:
        why = f" ({self.why})" if self.why else ""
        return f"must be in {self.text()}, the allowed range of {path}{why}"


_ANY = _Range()
_FIXED: dict[str, _Range] = {
    "current.speed": _Range(low=0.0, unit="m/s", why="the horizontal speed of the current"),
    "current.direction_deg": _ANY,
    "positioning.sigma": _Range(low=0.0, unit="m", why="the error of a fix, 1 sigma per axis"),
    "positioning.dropout": _Range(low=0.0, high=1.0, high_closed=False, why="the probability that a fix is lost"),
    "start.x": _ANY,
    "start.y": _ANY,
    "start.heading_deg": _ANY,
    "waves.significant_height": _Range(low=0.0, low_closed=False, unit="m",
                                       why="the sea's significant height (a mission without [waves] gets the default "
                                           "sea state with it)"),
    "legs.depth": _Range(low=0.0, low_closed=False, unit="m",
                         why="every leg's depth: the depth modes' target and until.depth"),
}
_EFFICIENCY = _Range(low=0.0, high=1.0, why="the fraction of its force the thruster delivers")
_POSITIVE_FACTOR = _Range(low=0.0, low_closed=False, relative=True,
                          why="a relative factor on a value that must stay positive")
_FACTOR = _Range(low=0.0, relative=True,
                 why="a relative factor; a negative one would reverse the sign of the coefficient")


def _fields(record: type) -> tuple[str, ...]:
    return tuple(field.name for field in dataclasses.fields(record))


#: The plant coefficients a dispersion may scale: section of the vehicle file -> its keys.
PLANT_KEYS: dict[str, tuple[str, ...]] = {
    "rigid_body": ("mass", "net_buoyancy"),
    "added_mass": _fields(AddedMass),
    "damping.linear": _fields(LinearDamping),
    "damping.quadratic": _fields(QuadraticDamping),
    "damping.lift": _fields(BodyLift),
    "thrusters[<i>]": ("max_force", "time_constant"),
}
_POSITIVE_PLANT_KEYS = ("rigid_body.mass", "thrusters[<i>].max_force")
#: Sections of the gains file a dispersion may not scale, and why.
UNDISPERSED_GAINS = {"loop": "the control period is not a gain: it sets the ticks and must be a whole number of "
                             "plant steps"}
#: The gains a dispersion may scale, ``{section: {key: whether it must stay > 0}}``.
GAIN_KEYS = {section: keys for section, keys in scalar_gains().items() if section not in UNDISPERSED_GAINS}

#: The forms of the allowed parameter paths, as the messages list them.
PARAMETER_FORMS = (
    "current.speed, current.direction_deg, "
    "plant.<section>.<key> for the sections rigid_body (mass, net_buoyancy), added_mass, damping.linear, "
    "damping.quadratic and damping.lift, plant.thrusters[<i>].max_force, plant.thrusters[<i>].time_constant, "
    "positioning.sigma, positioning.dropout, start.x, start.y, start.heading_deg, waves.significant_height, "
    "legs.depth, "
    f"thrusters.<{'|'.join(THRUSTER_NAMES)}>.efficiency, "
    f"{GAINS_KEY}.<section>.<key> for the numbers of the gains file but loop.control_period"
)


def _gain_parameter(path: str) -> tuple[_Range | None, str | None]:
    """The range of a ``gains.<section>.<key>`` factor, or (None, why the path is not one)."""
    section, _, key = path[len(GAINS_KEY) + 1:].partition(".")
    if section in UNDISPERSED_GAINS:
        return None, f"cannot be dispersed ({UNDISPERSED_GAINS[section]})"
    if section not in GAIN_KEYS:
        return None, f"unknown gains section {section!r} (allowed: {GAINS_KEY}.<{'|'.join(GAIN_KEYS)}>.<key>)"
    if key not in GAIN_KEYS[section]:
        return None, (f"{key!r} is not a gain the dispersion can scale "
                      f"(allowed in {GAINS_KEY}.{section}: {', '.join(GAIN_KEYS[section])})")
    return (_POSITIVE_FACTOR if GAIN_KEYS[section][key] else _FACTOR), None


def _plant_parts(path: str) -> tuple[list[str | int] | None, str | None]:
    """The key path in the vehicle file of ``plant.<...>`` and its section, or (None, why not)."""
    rest = path[len("plant."):]
    try:
        parts = parse_key_path(rest)
    except InputError:
        parts = []
    sections = ", ".join(
        f"plant.{section}.<{'|'.join(keys)}>" if len(keys) <= 2 else f"plant.{section}.<key>"
        for section, keys in PLANT_KEYS.items()
    )
    if not parts or format_key_path(parts) != rest or len(parts) < 2:
        return None, f"unknown plant parameter (allowed: {sections})"
    *head, key = parts
    if len(head) == 2 and head[0] == "thrusters" and isinstance(head[1], int):
        section = "thrusters[<i>]"
    elif all(isinstance(part, str) for part in head):
        section = ".".join(str(part) for part in head)
    else:
        section = ""
    if section not in PLANT_KEYS:
        return None, f"unknown plant parameter (allowed: {sections})"
    if key not in PLANT_KEYS[section]:
        shown = section.replace("<i>", str(head[1])) if section.startswith("thrusters") else section
        return None, (f"{key!r} is not a coefficient the dispersion can scale "
                      f"(allowed in {shown}: {', '.join(PLANT_KEYS[section])})")
    return parts, section


def _parameter(path: str) -> tuple[_Range | None, str | None]:
    """The allowed range of a parameter path, or (None, why the path is not allowed)."""
    if path in _FIXED:
        return _FIXED[path], None
    if path.startswith("plant."):
        parts, section = _plant_parts(path)
        if parts is None:
            return None, section
        general = f"{section}.{parts[-1]}"
        return (_POSITIVE_FACTOR if general in _POSITIVE_PLANT_KEYS else _FACTOR), None
    if path.startswith(f"{GAINS_KEY}."):
        return _gain_parameter(path)
    pieces = path.split(".")
    if len(pieces) == 3 and pieces[0] == "thrusters" and pieces[2] == "efficiency":
        if pieces[1] in THRUSTER_NAMES:
            return _EFFICIENCY, None
        return None, (f"unknown thruster {pieces[1]!r} "
                      f"(allowed: thrusters.<{'|'.join(THRUSTER_NAMES)}>.efficiency)")
    return None, f"unknown parameter (allowed: {PARAMETER_FORMS})"


def column_name(path: str) -> str:
    """The column of a dispersed parameter in a results table: its path, unchanged (paths are unique)."""
    allowed, why = _parameter(path)
    if allowed is None:
        raise InputError([f"{path}: {why}"], source="dispersion")
    return path


# --- reading and checking a file -------------------------------------------------------------------


def load_dispersion(path: str | Path) -> Dispersion:
    """Read and validate a dispersion file; every problem is listed in one :class:`InputError`."""
    path = Path(path)
    return dispersion_from_dict(read_toml(path, kind="dispersion file"), source=str(path))


_DISTRIBUTION_FIELDS = {name: _fields(record) for name, record in DISTRIBUTIONS.items()}
_DISTRIBUTION_KEYS = {key for keys in _DISTRIBUTION_FIELDS.values() for key in keys}
_NAMES = ", ".join(repr(name) for name in DISTRIBUTIONS)


def _is_distribution(table: dict[str, Any]) -> bool:
    """A table is a distribution (not a level of dotted keys) if it has a distribution key or a leaf."""
    return not table or bool(_DISTRIBUTION_KEYS & set(table)) or any(not isinstance(v, dict) for v in table.values())


def _flatten(table: dict[str, Any], prefix: str, found: list[tuple[str, Any]]) -> None:
    """Collect ``(path, table)`` from ``"a.b" = {...}`` (quoted keys) and ``a.b = {...}`` (dotted keys)."""
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict) and not _is_distribution(value):
            _flatten(value, path, found)
        else:
            found.append((path, value))


def dispersion_from_dict(data: dict[str, Any], source: str) -> Dispersion:
    """Validate a dispersion given as a dict (the contents of a file); ``source`` names it in messages."""
    problems: list[str] = []
    if not isinstance(data, dict):
        raise InputError([f"(top level) = {describe_value(data)}: must be a table"], source=source)
    for key in data:
        if key != "parameters":
            problems.append(f"{key}: unknown key (allowed here: parameters)")
    table = data.get("parameters")
    parameters: list[tuple[str, Distribution]] = []
    if "parameters" not in data:
        problems.append("parameters: missing (required)")
    elif not isinstance(table, dict):
        problems.append(f"parameters = {describe_value(table)}: must be a table")
    elif not table:
        problems.append("parameters = {}: must list at least one parameter")
    else:
        found: list[tuple[str, Any]] = []
        _flatten(table, "", found)
        seen: set[str] = set()
        for path, value in found:
            key = f"parameters.{path}"
            if path in seen:
                problems.append(f"{key}: given twice (once as a quoted key, once as dotted keys)")
                continue
            seen.add(path)
            allowed, why = _parameter(path)
            if allowed is None:
                problems.append(f"{key}: {why}")
            distribution = _distribution(key, value, problems)
            if distribution is not None and allowed is not None:
                problems.extend(_support_problems(key, path, distribution, allowed))
                parameters.append((path, distribution))
    if problems:
        raise InputError(problems, source=source)
    return Dispersion(source=source, parameters=tuple(parameters))


def _distribution(key: str, value: Any, problems: list[str]) -> Distribution | None:
    """Validate one distribution table (its own rules only); problems are added to ``problems``."""
    if not isinstance(value, dict):
        problems.append(f"{key} = {describe_value(value)}: must be a table such as "
                        "{ distribution = \"uniform\", low = ..., high = ... }")
        return None
    if "distribution" not in value:
        problems.append(f"{key}.distribution: missing (required: one of {_NAMES})")
        return None
    name = value["distribution"]
    if not isinstance(name, str) or name not in DISTRIBUTIONS:
        problems.append(f"{key}.distribution = {describe_value(name)}: must be one of {_NAMES}")
        return None
    try:
        distribution = validate_into(DISTRIBUTIONS[name], value, source="")
    except InputError as exc:
        problems.extend(f"{key}.{problem}" for problem in exc.problems)
        return None
    own: list[str] = []
    if isinstance(distribution, Uniform) and distribution.low > distribution.high:
        own.append(f"{key}.high = {distribution.high!r}: must be >= low = {distribution.low!r}")
    if isinstance(distribution, Grid):
        own.extend(_grid_problems(key, distribution))
    if isinstance(distribution, Choice) and distribution.weights is not None:
        weights, count = distribution.weights, len(distribution.values)
        shown = list(weights)
        if len(weights) != count:
            own.append(f"{key}.weights = {describe_value(shown)}: must have one weight per value "
                       f"({count} values, {len(weights)} weights)")
        negative = [index for index, weight in enumerate(weights) if weight < 0]
        for index in negative:
            own.append(f"{key}.weights[{index}] = {weights[index]!r}: must be >= 0")
        total = math.fsum(weights)
        if not negative and abs(total - 1.0) > WEIGHT_TOLERANCE:
            own.append(f"{key}.weights = {describe_value(shown)}: must sum to 1 (within 1e-9); "
                       f"they sum to {total:.12g}")
    problems.extend(own)
    return None if own else distribution


def _grid_problems(key: str, grid: Grid) -> list[str]:
    """A grid gives either ``values`` or all of ``low``, ``high`` and ``count``, with low <= high."""
    spaced = (grid.low, grid.high, grid.count)
    if grid.values is not None:
        given = [name for name, value in zip(("low", "high", "count"), spaced) if value is not None]
        return [f"{key}.{name}: not with values (a grid gives either values, or low, high and count)"
                for name in given]
    missing = [name for name, value in zip(("low", "high", "count"), spaced) if value is None]
    if missing:
        return [f"{key}: a grid needs values = [...] (at least one number), or low, high and count "
                f"(missing: {', '.join(missing)})"]
    if grid.low > grid.high:
        return [f"{key}.high = {grid.high!r}: must be >= low = {grid.low!r}"]
    return []


def _support_problems(key: str, path: str, distribution: Distribution, allowed: _Range) -> list[str]:
    """The values a distribution can give must lie in the parameter's range, where that can be known."""
    problems: list[str] = []
    # a spaced grid's points lie between its low and high, a listed one's are its values
    if isinstance(distribution, Uniform) or (isinstance(distribution, Grid) and distribution.values is None):
        for name in ("low", "high"):
            bound = getattr(distribution, name)
            if not allowed.contains(bound):
                problems.append(f"{key}.{name} = {bound!r}: {allowed.rule(path)}")
    elif isinstance(distribution, (Choice, Grid)):
        for index, value in enumerate(distribution.values):
            if not allowed.contains(value):
                problems.append(f"{key}.values[{index}] = {value!r}: {allowed.rule(path)}")
    elif allowed.relative:
        mean, std = distribution.mean, distribution.std
        lowest = mean - NORMAL_MARGIN * std
        if not lowest > 0.0:
            problems.append(
                f"{key}.std = {std!r}: a relative factor under a normal distribution needs "
                f"mean - 6 std > 0 (here {mean!r} - 6 x {std!r} = {lowest:.6g}); "
                + (f"use std < mean / 6 = {mean / NORMAL_MARGIN:.6g}" if mean > 0 else "the mean must be > 0")
                + ", or a uniform or choice distribution"
            )
    elif allowed.bounded:
        problems.append(f"{key}.distribution = 'normal': a normal distribution is unbounded; use uniform or "
                        f"choice for {path}, allowed range {allowed.text()}")
    return problems


# --- what needs the mission ------------------------------------------------------------------------


def _mission_source(loaded: LoadedMission) -> str:
    return str(loaded.path) if loaded.path is not None else f"mission {loaded.mission.name!r}"


def _base_dir(loaded: LoadedMission) -> Path | None:
    return loaded.path.parent if loaded.path is not None else None


def _plant_file(loaded: LoadedMission) -> Path:
    """The plant's vehicle file: the mission's ``[plant] vehicle`` if given, else its ``vehicle``."""
    mission = loaded.mission
    name = mission.plant.vehicle if mission.plant is not None and mission.plant.vehicle is not None else mission.vehicle
    return resolve_vehicle_path(name, relative_to=_base_dir(loaded))


def _file_value(data: dict[str, Any], parts: list[str | int]) -> tuple[Any, str | None]:
    """The value at ``parts`` in a vehicle file's contents, or (None, which part is missing)."""
    node: Any = data
    for depth, part in enumerate(parts):
        present = (isinstance(node, dict) and isinstance(part, str) and part in node) or (
            isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        )
        if not present:
            where = format_key_path(parts[: depth + 1])
            if isinstance(part, int) and isinstance(node, list):
                where += f" (it has {len(node)} thrusters, [0] to [{len(node) - 1}])"
            return None, where
        node = node[part]
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        return None, f"{format_key_path(parts)} as a number"
    return node, None


def check_against(dispersion: Dispersion, loaded: LoadedMission) -> None:
    """Raise :class:`InputError` (source: the dispersion file) for what the mission cannot take.

    Positioning parameters need a ``[positioning]`` section in the mission; a plant parameter needs
    its key in the plant's vehicle file. Messages name both the dispersion and the mission.
    """
    problems: list[str] = []
    mission_source = _mission_source(loaded)
    plant_data: dict[str, Any] | None = None
    plant_path: Path | None = None
    for path, _ in dispersion.parameters:
        key = f"parameters.{path}"
        if path.startswith("positioning.") and loaded.mission.positioning is None:
            problems.append(f"{key}: the mission {mission_source} has no [positioning] section "
                            "(add one there, or remove this parameter)")
        elif path == "positioning.sigma" and loaded.mission.positioning.kind != "fix":
            problems.append(f"{key}: the mission {mission_source} flies on [positioning] kind = "
                            f"{loaded.mission.positioning.kind!r}, which has no fixes to disperse the error of "
                            "(remove this parameter)")
        elif path.startswith("plant."):
            parts, why_not = _plant_parts(path)
            if parts is None:  # not from load_dispersion, which refuses such paths
                problems.append(f"{key}: {why_not}")
                continue
            if plant_data is None:
                plant_path = _plant_file(loaded)
                plant_data = read_toml(plant_path, kind="vehicle file")
            _, missing = _file_value(plant_data, parts)
            if missing is not None:
                problems.append(f"{key}: the plant vehicle file {plant_path} of the mission {mission_source} "
                                f"has no {missing}")
    if problems:
        raise InputError(problems, source=dispersion.source)


# --- drawing and applying --------------------------------------------------------------------------


def draw(dispersion: Dispersion, rng: np.random.Generator, point: int = 0) -> dict[str, float]:
    """One value per parameter, in file order: the grid parameters' values at grid point ``point``, the others
    drawn from ``rng`` only (one call of it per drawn parameter)."""
    values: dict[str, float] = {}
    on_grid = dispersion.grid_point(point)
    for path, distribution in dispersion.parameters:
        if isinstance(distribution, Grid):
            value = on_grid[path]
        elif isinstance(distribution, Uniform):
            value = rng.uniform(distribution.low, distribution.high)
        elif isinstance(distribution, Normal):
            value = rng.normal(distribution.mean, distribution.std)
        else:
            weights = None if distribution.weights is None else np.asarray(distribution.weights, dtype=float)
            if weights is not None:
                weights = weights / weights.sum()  # exactly 1 for numpy; the file's sum is within 1e-9
            value = distribution.values[int(rng.choice(len(distribution.values), p=weights))]
        values[path] = float(value)
    return values


def _drawn(values: dict[str, float]) -> str:
    return ", ".join(f"{path} = {value!r}" for path, value in values.items())


def _checked_values(loaded: LoadedMission, values: dict[str, Any]) -> list[str]:
    problems: list[str] = []
    for path, value in values.items():
        allowed, why = _parameter(path)
        if allowed is None:
            problems.append(f"{path}: {why}")
            continue
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            problems.append(f"{path} = {describe_value(value)}: must be a number")
        elif not math.isfinite(value):
            problems.append(f"{path} = {describe_value(value)}: must be a finite number (not nan or inf)")
        elif not allowed.contains(float(value)):
            problems.append(f"{path} = {float(value)!r}: {allowed.rule(path)}")
        if path.startswith("positioning.") and loaded.mission.positioning is None:
            problems.append(f"{path} = {describe_value(value)}: the mission has no [positioning] section")
    return problems


def apply(loaded: LoadedMission, values: dict[str, float]) -> LoadedMission:
    """A new mission with the dispersed ``values`` (path -> value) applied, validated again.

    The mission is rebuilt from its fields with :func:`~maresim.mission.loading.revalidated`
    (relative vehicle paths against the mission file's folder, or the working directory for a
    mission without a file); plant factors multiply the values of the plant's vehicle file, then the
    mission's ``[plant] scale`` applies on top. The controllers' vehicle is never changed; gains factors
    multiply the gains the mission flies (its gains file with its ``[gains]`` table). A value that
    breaks a rule raises :class:`InputError` naming the parameter and the value.
    """
    source = f"{_mission_source(loaded)} with dispersed values"
    problems = _checked_values(loaded, values)
    if problems:
        raise InputError(problems, source=source)
    values = {path: float(value) for path, value in values.items()}
    mission = loaded.mission
    data = dataclasses.asdict(mission)

    speed, direction = values.get("current.speed"), values.get("current.direction_deg")
    if speed is not None or direction is not None:
        current = data.get("current")
        north, east, down = current["velocity"] if current is not None else (0.0, 0.0, 0.0)
        if speed is None:
            speed = math.hypot(north, east)
        if direction is None:
            direction = math.degrees(math.atan2(east, north))
        heading = math.radians(direction)
        data["current"] = {
            "velocity": [speed * math.cos(heading), speed * math.sin(heading), down],
            "variation": current["variation"] if current is not None else None,
        }
    for name in ("sigma", "dropout"):
        if f"positioning.{name}" in values:
            data["positioning"][name] = values[f"positioning.{name}"]
    start = data["start"]
    position, attitude = list(start["position"]), list(start["attitude_deg"])
    position[0] += values.get("start.x", 0.0)
    position[1] += values.get("start.y", 0.0)
    attitude[2] += values.get("start.heading_deg", 0.0)
    start["position"], start["attitude_deg"] = position, attitude
    if "waves.significant_height" in values:  # a mission without [waves]: the default sea state (model.waves.Waves)
        data["waves"] = {**(data.get("waves") or {}), "significant_height": values["waves.significant_height"]}
    if "legs.depth" in values:
        for leg in data["legs"]:
            if isinstance(leg.get("vertical"), dict) and "depth" in leg["vertical"]:
                leg["vertical"]["depth"] = values["legs.depth"]
            if isinstance(leg.get("until"), dict) and leg["until"].get("depth") is not None:
                leg["until"]["depth"] = values["legs.depth"]
    faults = list(data["faults"])
    for path, value in values.items():
        pieces = path.split(".")
        if pieces[0] == "thrusters" and value < 1.0:  # a healthy thruster (1.0) is no fault
            faults.append({"kind": "thruster", "time": 0.0, "thruster": pieces[1], "efficiency": value})
    data["faults"] = faults
    for path, factor in values.items():
        if path.startswith(f"{GAINS_KEY}."):
            section, key = path[len(GAINS_KEY) + 1:].split(".")
            data[GAINS_KEY].setdefault(section, {})[key] = getattr(getattr(loaded.gains, section), key) * factor

    mission_values = {path: value for path, value in values.items() if not path.startswith("plant.")}
    try:
        rebuilt = revalidated(loaded, data, source)
    except InputError as exc:
        raise InputError([f"with {_drawn(mission_values)}: {p}" for p in exc.problems], source=source) from None

    factors = {path[len("plant."):]: value for path, value in values.items() if path.startswith("plant.")}
    if factors:
        vehicle, content = _dispersed_plant(rebuilt, factors, source)
        # the plant file as flown: a run folder holds it as plant.toml, so that its mission.toml flies this plant
        dispersed_file = InputFile(_plant_file(rebuilt), content)
        rebuilt = dataclasses.replace(rebuilt, plant_vehicle=vehicle,
                                      inputs={**rebuilt.inputs, PLANT_INPUT: dispersed_file})
    return rebuilt


def _dispersed_plant(loaded: LoadedMission, factors: dict[str, float], source: str) -> tuple[Any, bytes]:
    """The plant vehicle: the file's values times the factors, then the mission's ``[plant] scale``; and the
    dispersed vehicle file (TOML, before the scale), which loads as that vehicle again."""
    plant_path = _plant_file(loaded)
    data = read_toml(plant_path, kind="vehicle file")
    drawn = _drawn({f"plant.{key}": value for key, value in factors.items()})
    overrides: dict[str, float] = {}
    problems: list[str] = []
    for key, factor in factors.items():
        value, missing = _file_value(data, parse_key_path(key))
        if missing is not None:
            problems.append(f"plant.{key} = {factor!r}: the plant vehicle file {plant_path} has no {missing}")
        else:
            overrides[key] = value * factor
    if problems:
        raise InputError(problems, source=source)
    dispersed = apply_overrides(data, overrides, source=str(plant_path))
    try:
        vehicle = vehicle_from_dict(dispersed, source=f"{plant_path} with {drawn}")
        if loaded.mission.plant is not None:
            vehicle = scaled_vehicle(vehicle, loaded.mission.plant.scale)
    except InputError as exc:
        raise InputError([f"with {drawn}: the plant vehicle breaks a rule: {p}" for p in exc.problems],
                         source=source) from None
    header = "".join(f"# {line}\n" for line in (f"The plant vehicle {plant_path} with the dispersed factors", drawn))
    return vehicle, (header + tomli_w.dumps(dispersed)).encode("utf-8")


def example_path() -> Path:
    """The shipped example dispersion (for the built-in tour; valid for the paper missions too)."""
    from importlib import resources

    return Path(str(resources.files("maresim.campaign") / "data" / "example.dispersion.toml"))
