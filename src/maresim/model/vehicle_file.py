"""Reading vehicle files: built-in names or paths, overrides, and the physical rules a vehicle must obey.

A vehicle file is TOML with the sections of :class:`~maresim.model.vehicle.Vehicle`. Every key is
required and no unknown key is accepted; nothing is defaulted or silently corrected.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..validation import apply_overrides, read_toml, validate_into
from .vehicle import THRUSTER_NAMES, Vehicle, mass_matrix, thrust_allocation_matrix

#: Tolerance on |d| = 1 for a thruster direction, and on the symmetry of matrices (relative).
UNIT_TOLERANCE = 1e-6
SYMMETRY_TOLERANCE = 1e-9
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
    if not path.exists():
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
    return problems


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
        rank = int(np.linalg.matrix_rank(thrust_allocation_matrix(vehicle.thrusters_in_order())))
        if rank < len(THRUSTER_NAMES):
            problems.append(
                f"thrusters: the allocation matrix P has rank {rank}, need {len(THRUSTER_NAMES)} "
                f"(some thrusters push the same way from the same line)"
            )
    return problems
