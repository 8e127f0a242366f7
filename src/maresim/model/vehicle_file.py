"""Reading vehicle files: built-in names or paths, overrides, and the physical rules a vehicle must obey.

A vehicle file is TOML with the sections of :class:`~maresim.model.vehicle.Vehicle`. Every key is
required and no unknown key is accepted; nothing is defaulted or silently corrected.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..validation import DEPTH_LIMIT, SPEED_LIMIT, Range, apply_overrides, read_toml, validate_into
from .vehicle import (
    HORIZONTAL_AXES, HORIZONTAL_PAIR, THRUSTER_NAMES, VERTICAL_AXES, VERTICAL_PAIR, Vehicle, mass_matrix,
    thrust_allocation_matrix,
)

#: Tolerance on |d| = 1 for a thruster direction, and on the symmetry of matrices (relative).
UNIT_TOLERANCE = 1e-6
SYMMETRY_TOLERANCE = 1e-9
#: A thruster pair controls its two axes when the smallest singular value of its allocation on them
#: is at least this fraction of the largest (below it, the pseudo-inverse asks for absurd thrusts).
CONTROL_TOLERANCE = 1e-6

#: Plausible ranges of a vehicle's numbers, checked once the types pass (reasons in docs/limits.md).
_VEHICLE_SIZE = "from a hand-launched AUV to the largest UUV"
LENGTH = Range(0.1, 100.0, "m", _VEHICLE_SIZE)
DIAMETER = Range(0.01, 20.0, "m", _VEHICLE_SIZE)
MASS = Range(0.1, 100_000.0, "kg", _VEHICLE_SIZE)
MAX_FORCE = Range(0.01, 100_000.0, "N", "below 0.01 N a thruster cannot move even the smallest AUV")
TIME_CONSTANT = Range(0.0, 10.0, "s", "a thruster responds within seconds")
RATED_DEPTH = Range(0.0, DEPTH_LIMIT, "m", "down to the deepest ocean", low_open=True)
TOP_SPEED = Range(0.0, SPEED_LIMIT, "m/s", "no AUV is faster through the water", low_open=True)
#: A vehicle file's controller gains live beside it, named ``<vehicle>.gains.toml``.
GAINS_SUFFIX = ".gains.toml"


def builtin_vehicles() -> dict[str, Path]:
    """The vehicle files shipped with maresim, by name (``mares`` is the default)."""
    folder = resources.files("maresim.model") / "data"
    return {
        Path(str(entry)).stem: Path(str(entry))
        for entry in folder.iterdir()
        if str(entry).endswith(".toml") and not str(entry).endswith(GAINS_SUFFIX)
    }


def gains_path_for(vehicle_path: Path) -> Path:
    """The controller gains file of a vehicle file: ``mares.toml`` -> ``mares.gains.toml`` beside it."""
    return vehicle_path.with_name(vehicle_path.stem + GAINS_SUFFIX)


def resolve_vehicle_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """A built-in name (``"mares"``) or a file path (relative paths against ``relative_to``)."""
    builtins = builtin_vehicles()
    if isinstance(name_or_path, str) and name_or_path in builtins:
        return builtins[name_or_path]
    path = Path(name_or_path)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    if not os.path.lexists(path):  # a broken or looping link is left to read_toml, which says which
        known = ", ".join(sorted(builtins))
        raise InputError([f"unknown vehicle {str(name_or_path)!r}: not a built-in vehicle ({known}) and no such file"])
    return path


def load_vehicle(
    name_or_path: str | Path = "mares",
    overrides: dict[str, Any] | None = None,
    relative_to: Path | None = None,
) -> Vehicle:
    """Load and validate a vehicle file; ``overrides`` maps key paths (``"rigid_body.mass"``) to values."""
    path = resolve_vehicle_path(name_or_path, relative_to)
    data = apply_overrides(read_toml(path, kind="vehicle file"), overrides, source=str(path))
    return vehicle_from_dict(data, source=str(path))


def vehicle_from_dict(data: dict[str, Any], source: str) -> Vehicle:
    """Validate a vehicle given as a nested dict (the contents of a vehicle file)."""
    vehicle = validate_into(Vehicle, data, source)
    problems = physical_problems(vehicle)
    if problems:
        raise InputError(problems, source=source)
    return vehicle


def _symmetry_problem(matrix: np.ndarray) -> float:
    scale = max(float(np.abs(matrix).max()), 1e-300)
    return float(np.abs(matrix - matrix.T).max()) / scale


def physical_problems(vehicle: Vehicle) -> list[str]:
    """The rules the types alone cannot state: symmetric positive definite M, a full set of thrusters."""
    problems: list[str] = []
    inertia = np.asarray(vehicle.rigid_body.inertia)
    if _symmetry_problem(inertia) > SYMMETRY_TOLERANCE:
        problems.append(f"rigid_body.inertia = {inertia.tolist()}: must be symmetric")
    elif np.linalg.eigvalsh(inertia).min() <= 0:
        problems.append(
            f"rigid_body.inertia = {inertia.tolist()}: must be positive definite "
            f"(smallest eigenvalue {np.linalg.eigvalsh(inertia).min():.4g})"
        )
    added = vehicle.added_mass
    for first, second in (("Y_rdot", "N_vdot"), ("Z_qdot", "M_wdot")):
        a, b = getattr(added, first), getattr(added, second)
        if a != b:
            problems.append(
                f"added_mass.{first} = {a!r} and added_mass.{second} = {b!r}: "
                f"must be equal (M_A is symmetric for a body in an ideal fluid)"
            )
    total = mass_matrix(vehicle)
    if not problems:
        smallest = float(np.linalg.eigvalsh(total).min())
        if smallest <= 0:
            problems.append(
                f"rigid_body.mass and added_mass: the mass matrix M = M_RB + M_A is not positive definite "
                f"(smallest eigenvalue {smallest:.4g}); added-mass derivatives are negative under SNAME signs"
            )
    problems.extend(_thruster_problems(vehicle))
    problems.extend(plausibility_problems(vehicle))
    return problems


def plausibility_problems(vehicle: Vehicle) -> list[str]:
    """Numbers outside the plausible ranges of an AUV: a vehicle that cannot be, or cannot move.

    The rules relative to the mass or the length are checked only when those are plausible themselves.
    """
    description, body, limits = vehicle.vehicle, vehicle.rigid_body, vehicle.limits
    problems = [
        LENGTH.problem("vehicle.length", description.length),
        DIAMETER.problem("vehicle.diameter", description.diameter),
        MASS.problem("rigid_body.mass", body.mass),
        RATED_DEPTH.problem("limits.rated_depth", limits.rated_depth),
        TOP_SPEED.problem("limits.top_speed", limits.top_speed),
    ]
    points = [("rigid_body.center_of_gravity", body.center_of_gravity),
              ("rigid_body.center_of_buoyancy", body.center_of_buoyancy)]
    for index, thruster in enumerate(vehicle.thrusters):
        key = f"thrusters[{index}]"
        problems.append(MAX_FORCE.problem(f"{key}.max_force", thruster.max_force))
        problems.append(TIME_CONSTANT.problem(f"{key}.time_constant", thruster.time_constant))
        points.append((f"{key}.position", thruster.position))
    if not any(problems[:3]):  # length, diameter and mass are plausible
        problems.append(Range(-body.weight, body.weight, "N", "B - W within the weight m g: neither weightless in "
                              "water nor displacing twice its weight").problem("rigid_body.net_buoyancy",
                                                                             body.net_buoyancy))
        for key, point in points:
            if float(np.linalg.norm(point)) > description.length:
                problems.append(f"{key} = {list(point)}: must lie within the vehicle's length "
                                f"({description.length:g} m) of the body origin (the centre of buoyancy)")
        problems.append(_inertia_problem(vehicle))
    return [problem for problem in problems if problem]


def _inertia_problem(vehicle: Vehicle) -> str | None:
    """A symmetric positive definite inertia must also be that of a body no larger than the vehicle."""
    inertia = np.asarray(vehicle.rigid_body.inertia)
    if _symmetry_problem(inertia) > SYMMETRY_TOLERANCE or np.linalg.eigvalsh(inertia).min() <= 0:
        return None  # already reported by physical_problems
    first, second, third = np.linalg.eigvalsh(inertia)
    shown = f"rigid_body.inertia = {inertia.tolist()}"
    if first + second < third * (1.0 - SYMMETRY_TOLERANCE):
        return (f"{shown}: its principal moments {first:.4g}, {second:.4g}, {third:.4g} kg m^2 break "
                f"I1 + I2 >= I3, which the inertia of every real body obeys")
    body, size = vehicle.rigid_body, vehicle.vehicle
    largest = body.mass * (size.length ** 2 + size.diameter ** 2)
    if third > largest:
        return (f"{shown}: its largest principal moment {third:.4g} kg m^2 exceeds mass x (length^2 + diameter^2) "
                f"= {largest:.4g} kg m^2 (no part of the vehicle is that far from the origin)")
    return None


def _thruster_problems(vehicle: Vehicle) -> list[str]:
    problems: list[str] = []
    names = [t.name for t in vehicle.thrusters]
    if sorted(names) != sorted(THRUSTER_NAMES):
        problems.append(
            f"thrusters: the names are {', '.join(names)}; need exactly one each of {', '.join(THRUSTER_NAMES)}"
        )
    for index, thruster in enumerate(vehicle.thrusters):
        norm = float(np.linalg.norm(thruster.direction))
        if norm == 0.0:
            problems.append(f"thrusters[{index}].direction = {list(thruster.direction)}: must not be zero")
        elif abs(norm - 1.0) > UNIT_TOLERANCE:
            problems.append(
                f"thrusters[{index}].direction = {list(thruster.direction)}: must be a unit vector "
                f"(its length is {norm:.6g}, allowed 1 +- {UNIT_TOLERANCE:g})"
            )
    if not problems:
        allocation = thrust_allocation_matrix(vehicle.thrusters_in_order())
        rank = int(np.linalg.matrix_rank(allocation))
        if rank < len(THRUSTER_NAMES):
            problems.append(
                f"thrusters: the allocation matrix P has rank {rank}, need {len(THRUSTER_NAMES)} "
                f"(some thrusters push the same way from the same line)"
            )
        for pair, axes, what in ((HORIZONTAL_PAIR, HORIZONTAL_AXES, "surge and yaw"),
                                 (VERTICAL_PAIR, VERTICAL_AXES, "heave and pitch")):
            block = allocation[np.ix_(axes, [THRUSTER_NAMES.index(name) for name in pair])]
            singular = np.linalg.svd(block, compute_uv=False)
            if singular[-1] <= CONTROL_TOLERANCE * max(singular[0], 1e-300):
                problems.append(
                    f"thrusters: {pair[0]} and {pair[1]} cannot control {what} independently (their allocation on "
                    f"those axes, {(np.round(block, 6) + 0.0).tolist()}, is singular): the controllers need both"
                )
    return problems
