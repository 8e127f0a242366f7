"""Model error on purpose: a plant whose parameters differ from the controllers' nominal model.

:func:`scaled_vehicle` multiplies groups of a vehicle's numbers by relative factors (the ``[plant]
scale`` of a mission file) and validates the result as a vehicle file would be validated:

=====================  ==========================================================================
group                  what it multiplies
=====================  ==========================================================================
``mass``               ``rigid_body.mass`` (the weight follows; ``net_buoyancy`` = B - W is kept,
                       so the buoyancy moves with the weight)
``inertia``            every entry of ``rigid_body.inertia``
``added_mass``         every added-mass derivative, cross terms included
``linear_damping``     ``damping.linear``
``quadratic_damping``  ``damping.quadratic``
``lift``               ``damping.lift``
``buoyancy``           ``rigid_body.net_buoyancy`` (B - W)
``thrust``             nothing here: the runner applies it as a factor on the force each thruster
                       delivers, so the vehicle's ``max_force`` (the controllers' limit) is untouched
=====================  ==========================================================================

Centres of gravity and buoyancy, thruster geometry and limits are never changed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..errors import InputError
from .vehicle import Vehicle
from .vehicle_file import vehicle_from_dict

#: The groups a scale may name (the same as the fields of :class:`maresim.mission.schema.Scale`).
SCALE_GROUPS = (
    "mass", "inertia", "added_mass", "linear_damping", "quadratic_damping", "lift", "buoyancy", "thrust",
)


def scale_factors(scale: Any) -> dict[str, float]:
    """The factor of every group from a Scale record, a mapping (missing groups are 1) or None."""
    if scale is None:
        given: dict[str, Any] = {}
    elif isinstance(scale, Mapping):
        unknown = sorted(set(scale) - set(SCALE_GROUPS))
        if unknown:
            raise InputError(
                [f"scale.{name}: unknown group (allowed: {', '.join(SCALE_GROUPS)})" for name in unknown],
                source="plant scale",
            )
        given = dict(scale)
    else:
        given = {group: getattr(scale, group) for group in SCALE_GROUPS}
    factors = {group: given.get(group, 1.0) for group in SCALE_GROUPS}
    problems = [
        f"scale.{group} = {value!r}: must be a finite number > 0"
        for group, value in factors.items()
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0)
    ]
    if problems:
        raise InputError(problems, source="plant scale")
    return {group: float(value) for group, value in factors.items()}


def _times(table: dict[str, float], factor: float) -> dict[str, float]:
    return {key: value * factor for key, value in table.items()}


def scaled_vehicle(vehicle: Vehicle, scale: Any) -> Vehicle:
    """A new, validated vehicle with the groups of ``scale`` multiplied (``thrust`` is ignored here).

    ``scale`` is a :class:`~maresim.mission.schema.Scale`, a mapping from group name to factor, or
    None. The name and notes of the vehicle are kept. A scaled set that breaks a vehicle rule (for
    example a mass matrix that is no longer positive definite) raises :class:`InputError`.
    """
    factors = scale_factors(scale)
    data = dataclasses.asdict(vehicle)
    body = data["rigid_body"]
    body["mass"] *= factors["mass"]
    body["net_buoyancy"] *= factors["buoyancy"]
    body["inertia"] = [[entry * factors["inertia"] for entry in row] for row in body["inertia"]]
    data["added_mass"] = _times(data["added_mass"], factors["added_mass"])
    damping = data["damping"]
    damping["linear"] = _times(damping["linear"], factors["linear_damping"])
    damping["quadratic"] = _times(damping["quadratic"], factors["quadratic_damping"])
    damping["lift"] = _times(damping["lift"], factors["lift"])
    applied = ", ".join(f"{group} x{factor:g}" for group, factor in factors.items() if group != "thrust")
    return vehicle_from_dict(data, source=f"{vehicle.name} scaled ({applied})")
