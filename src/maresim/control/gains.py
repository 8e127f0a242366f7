"""Controller gains per vehicle (``<vehicle>.gains.toml``), and the controller vector the kernels read.

The paper gives no gains, saturations, thresholds or rates; they live in one file beside each vehicle
file. :func:`pack_controller` joins them with the reduced nominal models of section III (M and P^+
restricted to the vertical (u, w, q) and horizontal (u, v, r) subsystems) into one flat vector, for
the same reason as the packed vehicle: compiled code reads one array, with the offsets below.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import annotated_types
import numpy as np
from pydantic import Field
from pydantic.dataclasses import dataclass

from ..errors import InputError, describe_value
from ..layout import Fields, Layout
from ..model.vehicle import (
    HORIZONTAL_PAIR, THRUSTER_NAMES, VERTICAL_PAIR, Vehicle, mass_matrix, thrust_allocation_matrix,
)
from ..validation import (
    DEPTH_LIMIT, DISTANCE_LIMIT, RECORD_CONFIG, SPEED_LIMIT, Range, Real, Vector3, read_toml, validate_into,
)

Positive = Annotated[Real, Field(gt=0)]
NonNegative = Annotated[Real, Field(ge=0)]
_record = dataclass(frozen=True, slots=True, kw_only=True, config=RECORD_CONFIG)

#: Reduced models of section III: state indices into nu, and thruster indices into f_p.
VERTICAL_DOF = (0, 2, 4)  # u, w, q
HORIZONTAL_DOF = (0, 1, 5)  # u, v, r
VERTICAL_THRUSTERS = tuple(THRUSTER_NAMES.index(name) for name in VERTICAL_PAIR)  # fore, aft
HORIZONTAL_THRUSTERS = tuple(THRUSTER_NAMES.index(name) for name in HORIZONTAL_PAIR)  # port, starboard


@_record
class Loop:
    control_period: Positive


@_record
class VerticalVelocityGains:
    k_e: Positive
    max_error_w: Positive
    max_error_q: Positive


@_record
class HorizontalVelocityGains:
    k_e: Positive
    max_error_u: Positive
    max_error_r: Positive


@_record
class DepthPIGains:
    K_pz: NonNegative
    K_iz: NonNegative
    max_error_z: Positive
    max_w_ref: Positive


@_record
class PitchPIGains:
    """Pitch PI (eq. 37-38). Beyond ``priority_error_deg`` of pitch error the depth loop asks for no
    heave (w_ref = 0), so that the Munk moment, which grows with u w, cannot keep the pitch away."""

    K_ptheta: NonNegative
    K_itheta: NonNegative
    max_error_theta: Positive
    max_q_ref: Positive
    priority_error_deg: Annotated[Real, Field(gt=0, le=90)]


@_record
class BacksteppingGains:
    k_e: Positive
    k_alpha2: Positive
    delta: Vector3
    max_error_z: Positive
    max_error_theta: Positive


@_record
class HeadingGains:
    K_psi: Positive
    max_r_ref: Positive


@_record
class PathGains:
    """Line (eq. 39-45) or circle (eq. 51-57) following, at ``reference_speed``; scaled by eq. (50)."""

    reference_speed: Positive
    K_psi: Positive
    K_pd: NonNegative
    K_id: NonNegative
    max_integral_term: NonNegative
    proximity_distance: Positive
    approach_distance: Positive


@_record
class GotoGains:
    K_psi: Positive
    K_px: NonNegative
    K_ix: NonNegative
    K_pv: NonNegative
    K_py: NonNegative
    K_iy: NonNegative
    max_hold_speed: Positive
    proximity_distance: Positive
    approach_distance: Positive


@_record
class GotoHoldGains:
    """An addition to the paper: the hold law of a goto leg in weak currents (guidance/goto.py).

    Below ``weak_current`` (m/s) of current the leg holds with a law that does not depend on the current's
    direction; above ``strong_current`` it holds with the paper's eq. (63)-(64); in between it keeps the
    law it has (hysteresis). The hold law asks for the ground velocity -K_p (p - p_ref), turns the body
    axis (nose or tail) onto the water velocity that gives it at K_psi, and surges along it."""

    weak_current: Positive
    strong_current: Positive
    K_p: Positive
    K_psi: Positive
    turn_speed: Positive


@_record
class LosGains:
    """Lookahead line of sight on the segments of a waypoints or rows leg (Fossen 2011, eq. 10.73)."""

    lookahead: Positive


@_record
class IlosGains:
    """Integral line of sight (Borhaug, Pavlov and Pettersen 2008; Lekkas and Fossen 2014): the lookahead
    and the integral gain kappa (m/s) of psi_d = psi_l - atan((e + kappa y_int) / lookahead)."""

    lookahead: Positive
    kappa: Positive


@_record
class Gains:
    loop: Loop
    velocity_vertical: VerticalVelocityGains
    velocity_horizontal: HorizontalVelocityGains
    depth_pi: DepthPIGains
    pitch_pi: PitchPIGains
    depth_backstepping: BacksteppingGains
    heading: HeadingGains
    line: PathGains
    circle: PathGains
    goto: GotoGains
    goto_hold: GotoHoldGains
    los: LosGains
    ilos: IlosGains


#: Plausible lookahead distances of line of sight (a los leg's, and the gains file's los and ilos sections).
LOOKAHEAD_RANGE = Range(0.5, 10_000.0, "m", "from a third of the vehicle's length (shorter steers past the line) to the "
                        "largest circle")
#: Plausible ranges of the gains file (reasons in docs/limits.md), checked once the types pass.
CONTROL_PERIOD_RANGE = Range(0.001, 1.0, "s", "the loops must run faster than the vehicle moves, and a "
                             "shorter period only multiplies the ticks")
_SATURATIONS = {
    **dict.fromkeys(("max_error_w", "max_error_u", "max_w_ref", "max_hold_speed", "reference_speed", "weak_current",
                     "strong_current", "turn_speed"),
                    Range(0.0, SPEED_LIMIT, "m/s", "no AUV is faster through the water", low_open=True)),
    **dict.fromkeys(("max_error_q", "max_error_r", "max_q_ref", "max_r_ref"),
                    Range(0.0, math.pi, "rad/s", "at most half a turn per second", low_open=True)),
    "max_integral_term": Range(0.0, math.pi, "rad/s", "at most half a turn per second"),
    "max_error_theta": Range(0.0, math.pi / 2, "rad", "a pitch error of at most 90 deg", low_open=True),
    "max_error_z": Range(0.0, DEPTH_LIMIT, "m", "a depth error within the deepest ocean", low_open=True),
    **dict.fromkeys(("proximity_distance", "approach_distance"),
                    Range(0.0, DISTANCE_LIMIT, "m", "within the 100 km of a mission", low_open=True)),
    "lookahead": LOOKAHEAD_RANGE,
    "kappa": Range(0.0, SPEED_LIMIT, "m/s", "the integral of ILOS moves the aim point at most as fast as an AUV",
                   low_open=True),
}
#: Gains in 1/s: above 1 / control period a loop would remove more than its whole error in one tick,
#: and the sampled loop overshoots every tick.
RATE_GAINS = ("k_e", "K_pz", "K_ptheta", "K_psi", "K_px", "K_p")


def load_gains(path: Path) -> Gains:
    """Read and validate a gains file: types, unknown keys, signs, plausible ranges, and hysteresis
    (approach_distance > proximity_distance)."""
    gains = validate_into(Gains, read_toml(path, kind="gains file"), source=str(path))
    problems = gains_problems(gains)
    if problems:
        raise InputError(problems, source=str(path))
    return gains


def gains_problems(gains: Gains) -> list[str]:
    """The rules the types cannot state: plausible ranges, rate gains within the control rate (when the
    control period is plausible), hysteresis."""
    period = gains.loop.control_period
    problems = [CONTROL_PERIOD_RANGE.problem("loop.control_period", period)]
    for section in dataclasses.fields(gains):
        part = getattr(gains, section.name)
        for field in dataclasses.fields(part):
            key, value = f"{section.name}.{field.name}", getattr(part, field.name)
            if field.name in _SATURATIONS:
                problems.append(_SATURATIONS[field.name].problem(key, value))
            elif field.name in RATE_GAINS and period in CONTROL_PERIOD_RANGE and value * period > 1.0:
                problems.append(f"{key} = {value!r}: must be at most 1 / loop.control_period = {1.0 / period:g} 1/s "
                                f"(a larger gain removes more than the whole error in one control period)")
    for section in ("line", "circle", "goto"):
        part = getattr(gains, section)
        if part.approach_distance <= part.proximity_distance:
            problems.append(f"{section}.approach_distance = {part.approach_distance!r}: must exceed "
                            f"{section}.proximity_distance = {part.proximity_distance!r} (hysteresis)")
    problems.extend(_hold_problems(gains.goto_hold, gains.heading.max_r_ref))
    return [problem for problem in problems if problem]


def _hold_problems(hold: GotoHoldGains, max_r_ref: float) -> list[str]:
    """The weak-current hold law's rules: hysteresis, and the two conditions under which its bearing to the
    wanted velocity converges instead of circling (a turn faster than the line of sight rotates, also when
    the yaw rate saturates; docs/limits.md)."""
    problems = []
    if hold.strong_current <= hold.weak_current:
        problems.append(f"goto_hold.strong_current = {hold.strong_current!r}: must exceed goto_hold.weak_current = "
                        f"{hold.weak_current!r} (hysteresis)")
    if hold.K_p >= hold.K_psi:
        problems.append(f"goto_hold.K_p = {hold.K_p!r}: must be below goto_hold.K_psi = {hold.K_psi!r} (else the "
                        f"line of sight turns faster than the vehicle and it circles the target)")
    if hold.K_p >= 2.0 * max_r_ref:
        problems.append(f"goto_hold.K_p = {hold.K_p!r}: must be below 2 heading.max_r_ref = {2.0 * max_r_ref!r} 1/s "
                        f"(else the line of sight outruns the saturated turn and the vehicle circles the target)")
    return problems


# --- overrides: a mission's [gains] table, `maresim run --gains`, maresim.fly(gains=...) -------------

#: Where gains overrides live in a mission (its ``[gains]`` table) and how their keys are named in
#: messages and dispersion files: ``gains.<section>.<key>``.
GAINS_KEY = "gains"


def merged_overrides(*layers: Any) -> dict[str, Any]:
    """Gains overrides layered section by section ({section: {key: value}}); a later layer wins a key.

    A layer that is not a table is an InputError; a section that is not a table replaces the one
    before it, to be refused by :func:`override_gains` with its key.
    """
    merged: dict[str, Any] = {}
    for layer in layers:
        if not isinstance(layer, Mapping):
            raise InputError([f"{GAINS_KEY} = {describe_value(layer)}: must be a table of sections of the gains file, "
                              f"such as {{'line': {{'K_pd': 0.2}}}}"])
        for section, entries in layer.items():
            before = merged.get(section)
            if isinstance(before, Mapping) and isinstance(entries, Mapping):
                merged[section] = {**before, **entries}
            else:
                merged[section] = dict(entries) if isinstance(entries, Mapping) else entries
    return merged


def override_gains(gains: Gains, overrides: Mapping[str, Any]) -> Gains:
    """``gains`` with the entries of ``overrides`` ({section: {key: value}}, the gains file's structure)
    replaced, validated exactly like a gains file; problems name their keys ``gains.<section>.<key>``."""
    data: dict[str, Any] = dataclasses.asdict(gains)
    for section, entries in merged_overrides(overrides).items():
        if isinstance(data.get(section), dict) and isinstance(entries, dict):
            data[section].update(entries)
        else:  # an unknown section, or not a table: refused below as the file would be
            data[section] = entries
    try:
        result = validate_into(Gains, data, source="")
        problems = gains_problems(result)
    except InputError as exc:
        problems = exc.problems
    if problems:
        raise InputError([f"{GAINS_KEY}.{problem}" for problem in problems])
    return result


def scalar_gains() -> dict[str, dict[str, bool]]:
    """Every number of the gains file, ``{section: {key: whether it must be > 0 (else >= 0)}}``, read from
    the records' types (vectors such as ``depth_backstepping.delta`` are not numbers)."""
    found: dict[str, dict[str, bool]] = {}
    for section, record in typing.get_type_hints(Gains).items():
        for name, hint in typing.get_type_hints(record, include_extras=True).items():
            base, *extras = typing.get_args(hint) or (hint,)
            if base is float:
                bounds = [bound for extra in extras for bound in getattr(extra, "metadata", ())]
                found.setdefault(section, {})[name] = any(isinstance(bound, annotated_types.Gt) for bound in bounds)
    return found


class PathGain(Fields):
    """A block of PathGains (line or circle following), at these offsets relative to the block's start."""

    SPEED = 1  # reference_speed (m/s), the speed the gains are scaled from (eq. 50)
    K_PSI = 1  # K_psi (1/s)
    K_PD = 1  # K_pd, on the cross-track error
    K_ID = 1  # K_id, on its integral
    MAX_INTEGRAL = 1  # bound of the integral term (rad/s)
    PROXIMITY = 1  # proximity_distance (m): closer, the path law takes over
    APPROACH = 1  # approach_distance (m): farther, the approach law again (hysteresis)


PATH = Layout.of("path gains", PathGain)


class Gain(Fields):
    """The controller vector: the gains of the gains file (SI units, angles in rad) and the reduced nominal
    models of section III (matrices row-major)."""

    CONTROL_PERIOD = 1  # s
    VV_K_E = 1  # vertical velocity (eq. 5-13): k_e (1/s), error bounds (m/s, rad/s)
    VV_MAX_W = 1
    VV_MAX_Q = 1
    VH_K_E = 1  # horizontal velocity (eq. 14): k_e (1/s), error bounds (m/s, rad/s)
    VH_MAX_U = 1
    VH_MAX_R = 1
    DZ_KP = 1  # depth PI: K_pz, K_iz, max error (m), max w_ref (m/s)
    DZ_KI = 1
    DZ_MAX_ERROR = 1
    DZ_MAX_W = 1
    PT_KP = 1  # pitch PI: K_ptheta, K_itheta, max error (rad), max q_ref (rad/s)
    PT_KI = 1
    PT_MAX_ERROR = 1
    PT_MAX_Q = 1
    BS_K_E = 1  # depth backstepping: k_e, k_alpha2
    BS_K_ALPHA2 = 1
    BS_DELTA = 3  # delta
    BS_MAX_Z = 1  # backstepping error bounds: depth (m), pitch (rad)
    BS_MAX_THETA = 1
    HEADING_K_PSI = 1  # heading: K_psi (1/s), max r_ref (rad/s)
    MAX_R_REF = 1
    LINE = PATH.size  # line following (eq. 39-45): a PATH block
    CIRCLE = PATH.size  # circle following (eq. 51-57): a PATH block
    GOTO_K_PSI = 1  # go-to gains
    GOTO_K_PX = 1
    GOTO_K_IX = 1
    GOTO_K_PV = 1
    GOTO_K_PY = 1
    GOTO_K_IY = 1
    GOTO_MAX_HOLD_SPEED = 1  # m/s
    GOTO_PROXIMITY = 1  # m (hysteresis)
    GOTO_APPROACH = 1
    M_VERTICAL = 9  # reduced M of (u, w, q) and (u, v, r), 3 x 3
    M_HORIZONTAL = 9
    PINV_VERTICAL = 6  # reduced P^+ (fore, aft) and (port, starboard), 2 x 3
    PINV_HORIZONTAL = 6
    PT_PRIORITY_ERROR = 1  # pitch_pi.priority_error_deg, in rad
    GH_WEAK = 1  # goto_hold: current speeds of the switch between the laws (m/s, hysteresis)
    GH_STRONG = 1
    GH_K_P = 1  # goto_hold: K_p (1/s), K_psi (1/s), turn_speed (m/s)
    GH_K_PSI = 1
    GH_TURN_SPEED = 1
    LOS_LOOKAHEAD = 1  # m: los.lookahead (waypoints and rows legs)
    ILOS_LOOKAHEAD = 1  # m, m/s: ilos.lookahead, ilos.kappa
    ILOS_KAPPA = 1


CONTROLLER = Layout.of("controller", Gain)
CONTROLLER_SIZE = CONTROLLER.size


def reduced_model(vehicle: Vehicle, dof: tuple[int, ...], thrusters: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """M and P^+ of a reduced subsystem (rows and columns ``dof`` of eq. 4, thruster columns ``thrusters``)."""
    index = np.array(dof)
    reduced_mass = mass_matrix(vehicle)[np.ix_(index, index)]
    allocation = thrust_allocation_matrix(vehicle.thrusters_in_order())[np.ix_(index, np.array(thrusters))]
    return reduced_mass, np.linalg.pinv(allocation)


def pack_path(path: PathGains) -> np.ndarray:
    """A PATH block: the gains of line or circle following."""
    return PATH.pack(
        SPEED=path.reference_speed, K_PSI=path.K_psi, K_PD=path.K_pd, K_ID=path.K_id,
        MAX_INTEGRAL=path.max_integral_term, PROXIMITY=path.proximity_distance, APPROACH=path.approach_distance,
    )


def pack_controller(vehicle: Vehicle, gains: Gains) -> np.ndarray:
    """The controller vector: gains of ``gains`` and the reduced nominal models of ``vehicle``."""
    vv, vh = gains.velocity_vertical, gains.velocity_horizontal
    dz, pt, bs, heading, g = gains.depth_pi, gains.pitch_pi, gains.depth_backstepping, gains.heading, gains.goto
    vertical_mass, vertical_pinv = reduced_model(vehicle, VERTICAL_DOF, VERTICAL_THRUSTERS)
    horizontal_mass, horizontal_pinv = reduced_model(vehicle, HORIZONTAL_DOF, HORIZONTAL_THRUSTERS)
    return CONTROLLER.pack(
        CONTROL_PERIOD=gains.loop.control_period,
        VV_K_E=vv.k_e, VV_MAX_W=vv.max_error_w, VV_MAX_Q=vv.max_error_q,
        VH_K_E=vh.k_e, VH_MAX_U=vh.max_error_u, VH_MAX_R=vh.max_error_r,
        DZ_KP=dz.K_pz, DZ_KI=dz.K_iz, DZ_MAX_ERROR=dz.max_error_z, DZ_MAX_W=dz.max_w_ref,
        PT_KP=pt.K_ptheta, PT_KI=pt.K_itheta, PT_MAX_ERROR=pt.max_error_theta, PT_MAX_Q=pt.max_q_ref,
        BS_K_E=bs.k_e, BS_K_ALPHA2=bs.k_alpha2, BS_DELTA=bs.delta, BS_MAX_Z=bs.max_error_z,
        BS_MAX_THETA=bs.max_error_theta,
        HEADING_K_PSI=heading.K_psi, MAX_R_REF=heading.max_r_ref,
        LINE=pack_path(gains.line), CIRCLE=pack_path(gains.circle),
        GOTO_K_PSI=g.K_psi, GOTO_K_PX=g.K_px, GOTO_K_IX=g.K_ix, GOTO_K_PV=g.K_pv, GOTO_K_PY=g.K_py,
        GOTO_K_IY=g.K_iy, GOTO_MAX_HOLD_SPEED=g.max_hold_speed, GOTO_PROXIMITY=g.proximity_distance,
        GOTO_APPROACH=g.approach_distance,
        M_VERTICAL=vertical_mass, M_HORIZONTAL=horizontal_mass,
        PINV_VERTICAL=vertical_pinv, PINV_HORIZONTAL=horizontal_pinv,
        PT_PRIORITY_ERROR=np.radians(pt.priority_error_deg),
        GH_WEAK=gains.goto_hold.weak_current, GH_STRONG=gains.goto_hold.strong_current, GH_K_P=gains.goto_hold.K_p,
        GH_K_PSI=gains.goto_hold.K_psi, GH_TURN_SPEED=gains.goto_hold.turn_speed,
        LOS_LOOKAHEAD=gains.los.lookahead, ILOS_LOOKAHEAD=gains.ilos.lookahead, ILOS_KAPPA=gains.ilos.kappa,
    )
