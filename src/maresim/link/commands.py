"""A command to the link: references for the external parts of the legs (u, r, w, q, tracked by the paper's
velocity controllers, eq. 12) and/or the four thrusts (port, starboard, fore, aft; N) for the parts with
``control = "thrust"``, each within the vehicle's bounds. A command outside them is refused whole, with the
reason, and never reaches the plant: a codec hands the link what arrived, the link judges it."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from ..mission.loading import LoadedMission
from ..validation import TURN_RATE

#: The references a command may carry, in Simulation.set_references' names.
REFERENCES = ("u", "r", "w", "q")
#: Why a command is refused (LinkCounters.refused's keys): a value that is not a finite number, or one beyond the
#: vehicle's bounds, or a command of nothing (no reference and no thrust) or of the wrong shape.
NOT_FINITE, OUT_OF_RANGE, MALFORMED = "not finite", "out of range", "malformed"
REFUSALS = (NOT_FINITE, OUT_OF_RANGE, MALFORMED)


@dataclasses.dataclass(frozen=True, slots=True)
class CommandBounds:
    """The largest magnitude of each reference (u, w: the vehicle's top speed, m/s; r, q: TURN_RATE, rad/s) and
    of each thrust (its thruster's max_force, N), from the nominal vehicle (the one the controllers know)."""

    references: tuple[float, float, float, float]  # in REFERENCES' order
    thrust: tuple[float, float, float, float]

    @classmethod
    def of(cls, loaded: LoadedMission) -> CommandBounds:
        speed, rate = loaded.vehicle.limits.top_speed, TURN_RATE.high
        return cls((speed, rate, speed, rate), tuple(thruster.max_force for thruster in loaded.vehicle.thrusters_in_order()))


class Command(NamedTuple):
    """A command accepted by the link: ``stamp`` (mission time it arrived at), ``due`` (when it reaches the
    plant: stamp plus the link's delay), its references (None: not set, the held one stays) and thrusts. A
    NamedTuple: a link makes one per command, and a frozen dataclass costs several times more to make."""

    stamp: float
    due: float
    references: tuple[float | None, float | None, float | None, float | None]
    thrust: tuple[float, float, float, float] | None


def _real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) or _is_numpy_real(value)


def _is_numpy_real(value) -> bool:
    kind = getattr(getattr(value, "dtype", None), "kind", None)
    return kind in ("f", "i", "u") and getattr(value, "ndim", None) == 0


def _float(value) -> float:
    try:
        return float(value)
    except OverflowError:  # an int past a float's range
        return math.inf


def judge(bounds: CommandBounds, references: tuple, thrust) -> tuple[tuple | None, tuple | None, str | None, str]:
    """(references, thrusts, None, "") for a command within ``bounds`` (``references`` u, r, w, q, each None when
    not given); else (None, None, the refusal of REFUSALS, a message naming the value and the allowed range)."""
    judged = references
    for value, limit in zip(references, bounds.references):
        # the usual command, floats within the bounds, takes one test a value (NaN fails the comparisons)
        if value is not None and not (type(value) is float and -limit <= value <= limit):
            judged = None
            break
    if judged is None:
        judged = []
        for name, value, limit in zip(REFERENCES, references, bounds.references):
            if value is None:
                judged.append(None)
                continue
            if not _real(value):
                return None, None, MALFORMED, f"{name} = {value!r}: must be a number"
            value = _float(value)
            if not math.isfinite(value):
                return None, None, NOT_FINITE, f"{name} = {value!r}: must be finite"
            if abs(value) > limit:
                return None, None, OUT_OF_RANGE, f"{name} = {value!r}: must be in [{-limit:g}, {limit:g}]"
            judged.append(value)
        judged = tuple(judged)
    thrusts = None
    if thrust is not None:
        try:
            values = list(thrust)
        except TypeError:
            return None, None, MALFORMED, f"thrust = {thrust!r}: must be 4 numbers (port, starboard, fore, aft; N)"
        if len(values) != 4 or not all(_real(value) for value in values):
            return None, None, MALFORMED, f"thrust = {thrust!r}: must be 4 numbers (port, starboard, fore, aft; N)"
        values = [_float(value) for value in values]
        if not all(math.isfinite(value) for value in values):
            return None, None, NOT_FINITE, f"thrust = {values!r}: must be finite"
        for index, (value, limit) in enumerate(zip(values, bounds.thrust)):
            if abs(value) > limit:
                return None, None, OUT_OF_RANGE, (f"thrust[{index}] = {value!r} N: must be in [{-limit:g}, {limit:g}] "
                                                  f"(the thruster's max_force)")
        thrusts = tuple(values)
    if thrusts is None and judged.count(None) == 4:
        return None, None, MALFORMED, "a command of nothing: give references (u, r, w, q) and/or thrust"
    return judged, thrusts, None, ""
