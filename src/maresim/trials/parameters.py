"""The coefficients ``maresim identify`` may free, by the vehicle file's own keys, with the bounds that keep
each one's physical sign (issue 21, section 3; docs/trials.md, "Identifying coefficients").

A parameter is named by its short name (``X_u``) or its key path in the vehicle file
(``damping.linear.X_u``); the CG's height is ``z_g`` or ``rigid_body.center_of_gravity[2]``. The
delivered-thrust gains, ``thrust_gain.horizontal`` (port and starboard) and ``thrust_gain.vertical`` (fore
and aft), are not keys of a vehicle file: they multiply the thrust the log commands (a delivered thrust
gain of 0.8 means the thrusters give 80 % of what the vehicle asked of them), as the runner's
``[plant] scale.thrust`` does for all four.

Signs follow SNAME (docs/conventions.md): damping and lift derivatives are never positive (eq. (4)'s D_V
dissipates), the diagonal added-mass derivatives are never positive (M_A is positive definite), gains are
positive; ``net_buoyancy`` lies within plus or minus the weight and ``z_g`` within the hull's radius.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..model.packed import pack_vehicle
from ..model.vehicle import HORIZONTAL_PAIR, THRUSTER_NAMES, VERTICAL_PAIR, Vehicle
from ..model.vehicle_file import vehicle_from_dict
from ..validation import parse_key_path

#: The rows of eq. (4) (indices into nu = [u v w p q r]) and the subsystem each is.
SURGE, SWAY, HEAVE, ROLL, PITCH, YAW = range(6)
_AXES = "uvwpqr"
_FORCES = "XYZKMN"
#: The two delivered-thrust gains: their names and the thrusters each multiplies.
THRUST_GAINS = {"thrust_gain.horizontal": HORIZONTAL_PAIR, "thrust_gain.vertical": VERTICAL_PAIR}


@dataclasses.dataclass(frozen=True)
class FreeParameter:
    """One coefficient identification may free: its short ``name``, its ``key`` in the vehicle file (None for
    a thrust gain), its SI ``unit``, the ``bounds`` that keep its physical sign, and the ``rows`` of eq. (4)
    whose equation error the first estimate fits it on (its own axis; both axes of a thrust pair)."""

    name: str
    key: str | None
    unit: str
    bounds: tuple[float, float]
    rows: tuple[int, ...]
    why: str

    def value_in(self, vehicle: Vehicle) -> float:
        """The parameter's value in ``vehicle`` (1 for a thrust gain: a vehicle file delivers what it is asked)."""
        if self.key is None:
            return 1.0
        node = vehicle
        for part in parse_key_path(self.key):
            node = node[part] if isinstance(part, int) else getattr(node, part)
        return float(node)


def _catalogue() -> dict[str, FreeParameter]:
    dissipative = "a damping derivative dissipates under SNAME signs: <= 0"
    units = ("kg/s", "kg/s", "kg/s", "kg m^2/s", "kg m^2/s", "kg m^2/s")
    quadratic_units = ("kg/m", "kg/m", "kg/m", "kg m^2", "kg m^2", "kg m^2")
    added_units = ("kg", "kg", "kg", "kg m^2", "kg m^2", "kg m^2")
    entries: list[FreeParameter] = []
    for row, (force, axis) in enumerate(zip(_FORCES, _AXES)):
        entries.append(FreeParameter(f"{force}_{axis}", f"damping.linear.{force}_{axis}", units[row],
                                     (-math.inf, 0.0), (row,), dissipative))
    for row, (force, axis) in enumerate(zip(_FORCES, _AXES)):
        entries.append(FreeParameter(f"{force}_{axis}{axis}", f"damping.quadratic.{force}_{axis}{axis}",
                                     quadratic_units[row], (-math.inf, 0.0), (row,), dissipative))
    lift = "body lift opposes the cross flow for either sign of u: <= 0"
    entries.append(FreeParameter("Y_uv", "damping.lift.Y_uv", "kg/m", (-math.inf, 0.0), (SWAY,), lift))
    entries.append(FreeParameter("Z_uw", "damping.lift.Z_uw", "kg/m", (-math.inf, 0.0), (HEAVE,), lift))
    for row, (force, axis) in enumerate(zip(_FORCES, _AXES)):
        entries.append(FreeParameter(f"{force}_{axis}dot", f"added_mass.{force}_{axis}dot", added_units[row],
                                     (-math.inf, 0.0), (row,), "a diagonal added mass adds inertia: <= 0"))
    entries.append(FreeParameter("net_buoyancy", "rigid_body.net_buoyancy", "N", (-math.inf, math.inf),
                                 (HEAVE,), "B - W, within the weight (checked on the vehicle)"))
    entries.append(FreeParameter("z_g", "rigid_body.center_of_gravity[2]", "m", (-math.inf, math.inf),
                                 (PITCH, ROLL), "the CG's height below the CB, within the hull's radius"))
    entries.append(FreeParameter("thrust_gain.horizontal", None, "1", (0.0, math.inf), (SURGE, YAW),
                                 "delivered / commanded thrust of port and starboard: > 0"))
    entries.append(FreeParameter("thrust_gain.vertical", None, "1", (0.0, math.inf), (HEAVE, PITCH),
                                 "delivered / commanded thrust of fore and aft: > 0"))
    return {entry.name: entry for entry in entries}


#: Every parameter that may be freed, by its short name, in the order identify reports them.
PARAMETERS: dict[str, FreeParameter] = _catalogue()
_BY_KEY = {entry.key: entry for entry in PARAMETERS.values() if entry.key is not None}
_ALIASES = {"rigid_body.center_of_gravity.z": PARAMETERS["z_g"]}


def free_parameters(names: Iterable[str], source: str = "free") -> tuple[FreeParameter, ...]:
    """The parameters named (short names or key paths), in the order given; an unknown name, a repeated one
    or none at all is refused, listing the allowed names."""
    names = [names] if isinstance(names, str) else list(names)
    problems, chosen = [], []
    for name in names:
        entry = PARAMETERS.get(name) or _BY_KEY.get(name) or _ALIASES.get(name) if isinstance(name, str) else None
        if entry is None:
            problems.append(f"{name!r} is not a parameter identify can free; allowed (short names, or the vehicle "
                            f"file's key paths such as damping.linear.X_u): {', '.join(PARAMETERS)}")
        elif entry in chosen:
            problems.append(f"{name!r} names {entry.name}, freed twice")
        else:
            chosen.append(entry)
    if not names:
        problems.append(f"no parameter to free; allowed: {', '.join(PARAMETERS)}")
    problems.extend(_confounded(chosen))
    if problems:
        raise InputError(problems, source=source)
    return tuple(chosen)


def _confounded(chosen: Sequence[FreeParameter]) -> list[str]:
    """A thrust gain freed with an added mass of an axis its pair drives: refused. The gain g, the axis's
    damping and its inertia (m - X_udot) scale together (g f = (m - X_udot) u_dot + d(u) is the same motion as
    f = ((m - X_udot) / g) u_dot + d(u) / g), only the small Munk moment tells them apart, and the fit can land
    on a wrong answer with narrow intervals (measured: the surge steps with X_u, X_uu, X_udot and the stern
    pair's gain, the gain 1.28 for a true 0.8, about 11 standard errors off, nothing flagged)."""
    problems = []
    for gain in (entry for entry in chosen if entry.name in THRUST_GAINS):
        for mass in (entry for entry in chosen if entry.key is not None and entry.key.startswith("added_mass.")
                     and set(entry.rows) & set(gain.rows)):
            problems.append(f"{gain.name} and {mass.name} cannot be freed together: the pair's gain, its axes' "
                            f"damping and the added mass {mass.name} scale together (only the small Munk moment "
                            f"separates them), so the trials cannot tell them apart; free one of them (keep "
                            f"{mass.name} at the vehicle file's value, or measure the gain apart, e.g. by a bollard "
                            f"pull, and fly it as [plant] scale.thrust)")
    return problems


def bounds_for(parameters: Sequence[FreeParameter], vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of each parameter on ``vehicle``: the sign bounds, net buoyancy within the weight,
    z_g within the hull's radius (a little inside, so that a bound never sits on a rule of the vehicle file)."""
    lower, upper = [], []
    for entry in parameters:
        low, high = entry.bounds
        if entry.name == "net_buoyancy":
            low, high = -0.999 * vehicle.rigid_body.weight, 0.999 * vehicle.rigid_body.weight
        elif entry.name == "z_g":
            low, high = -0.5 * vehicle.vehicle.diameter, 0.5 * vehicle.vehicle.diameter
        lower.append(low)
        upper.append(high)
    return np.array(lower), np.array(upper)


def with_values(vehicle: Vehicle, values: Mapping[str, float], source: str = "identified") -> Vehicle:
    """``vehicle`` with the vehicle-file parameters of ``values`` (short names) set, validated as a vehicle file
    (a thrust gain is not part of a vehicle: it is left out here, see :func:`thrust_efficiency`)."""
    data = dataclasses.asdict(vehicle)
    for name, value in values.items():
        entry = PARAMETERS[name]
        if entry.key is None:
            continue
        *path, last = parse_key_path(entry.key)
        parent, node = None, data
        for part in path:
            parent, node = node, node[part]
            if isinstance(node, tuple):  # a vector (the CG) read back by asdict as a tuple
                node = parent[part] = list(node)
        node[last] = float(value)
    return vehicle_from_dict(data, source=source)


def packed_with(vehicle: Vehicle, values: Mapping[str, float]) -> np.ndarray:
    """The packed plant vector (:mod:`maresim.model.packed`) of ``vehicle`` with ``values`` set."""
    return pack_vehicle(with_values(vehicle, values))


def thrust_efficiency(values: Mapping[str, float]) -> np.ndarray:
    """The factor on each thruster's delivered force (port, starboard, fore, aft) from the thrust gains of
    ``values`` (1 for a pair whose gain is not given)."""
    factor = np.ones(len(THRUSTER_NAMES))
    for name, pair in THRUST_GAINS.items():
        if name in values:
            for thruster in pair:
                factor[THRUSTER_NAMES.index(thruster)] = float(values[name])
    return factor
