"""The python-control adapter: trim, linearisation and the nonlinear plant as python-control systems.

- :func:`trim` finds the thrusts and the heave velocity of steady, straight, level flight (constant depth
  and heading, roll 0) at a given surge ``u`` through the water, by a Newton iteration on the plant's own
  state derivative (the compiled :func:`maresim.model.plant.state_derivative`: eq. (4) solved for
  v_r_dot, and the kinematics of eq. (2)-(3)).
- :func:`linearize` returns the ``control.StateSpace`` of the plant about a trim, from central finite
  differences of that same derivative.
- :func:`plant_system` returns the nonlinear plant as a ``control.NonlinearIOSystem``, for python-control's
  own simulation tools (``control.input_output_response``).

States (12): x y z phi theta psi (NED position and zyx Euler angles) and u v w p q r (velocity through the
water, body axes), in the plant's order. Inputs (4): the thrusts f_port, f_starboard, f_fore, f_aft (N)
*as delivered*: the thrust state of a vehicle with a thruster lag (``time_constant > 0``) is replaced by
the input, so the lag is not modelled here (the default vehicle has none). Outputs: the 12 states.

Readings the brief of the adapter leaves open:

- The vertical pair sets heave and pitch independently, so level flight at speed ``u`` is possible at any
  small pitch: the trims form a one-parameter family. :func:`trim` takes the pitch as given
  (``pitch``, default 0: the attitude at which the paper's controllers hold depth) and solves for the
  four thrusts and the heave velocity w through the water that make the 6 velocity derivatives of eq.
  (4) and the depth rate zero (Newton on the finite-difference Jacobian of :func:`central_jacobian`, least squares on the 7
  equations: a vehicle asymmetric enough that no wings-level trim exists is reported, not hidden).
- Current: a uniform current (NED, constant) moves the whole water, and eq. (4) is written in the
  velocity through the water (docs/conventions.md), so steady flight in a current is the same relative
  motion as in still water. A horizontal current changes only the ground track (x_dot, y_dot), never
  the trim; a vertical component changes w (the vehicle must climb through the water as fast as the
  water sinks). The linear model's matrices do not depend on the current.
- The quadratic damping terms |v| v have no second derivative at v = 0, where every trim sits in
  sway, roll, pitch and yaw rate: a plain central difference there is off by X_|v|v h / m. The
  derivative is taken as 2 D(h) - D(2 h) from two central differences D, which cancels that first-order
  error and keeps the second-order accuracy of the central difference on the smooth terms.

Open-loop stability at speed: the linear model of the default MARES at u = 1 m/s has a real pole at
+1.22 /s in yaw (sway-yaw, with a little roll) and a complex pair at +0.49 +- 0.06j /s in pitch
(heave-pitch). They are the Munk moment: a hull moving at speed u with a small angle of attack feels a
moment (X_udot - Z_wdot) u w (from the added-mass Coriolis matrix C_A of eq. 4, Fossen 2021 eq. 6.43)
that turns it further across the flow, and MARES has no fins to oppose it. In yaw nothing restores at
all; in pitch the restoring moment of the CG below the CB (W BG, about 6.3 N m/rad) is smaller than the
Munk moment (about 29 u^2 N m/rad), so pitch diverges too, more slowly. The velocity controllers of the
paper (or an LQR on this model) stabilise both.

Nothing here prints. Bad input raises :class:`maresim.errors.InputError`. Needs python-control
(``pip install "maresim[control]"``).
"""

from __future__ import annotations

import dataclasses
import numbers
import sys
from collections.abc import Sequence

import numpy as np

try:
    import control
except ImportError as error:  # pragma: no cover - the [control] extra is missing
    raise ImportError('maresim.linear needs python-control: pip install "maresim[control]"') from error

from .errors import InputError, describe_value
from .layout import Fields, Layout
from .model.packed import max_force, pack_vehicle
from .model.plant import STATE_SIZE, state_derivative
from .model.state import POSE_AND_VELOCITY, POSE_AND_VELOCITY_SLOTS, THRUST_SLOTS, State
from .model.vehicle import THRUSTER_NAMES, Vehicle
from .validation import Range

#: The states of the linear and nonlinear systems (the plant's first 12, without the thrust states).
STATE_NAMES = POSE_AND_VELOCITY
#: The inputs: the thrusts as delivered, named like the log's columns (N).
INPUT_NAMES = tuple(f"f_{name}" for name in THRUSTER_NAMES)
#: Indices of eq. (4)'s velocity derivatives and of the depth rate in the 12-state derivative.
VELOCITY = slice(int(State.U), int(State.R) + 1)
DEPTH_RATE = int(State.Z)
#: Newton's stopping rule: the largest residual (m/s^2, rad/s^2, m/s) and the most iterations.
RESIDUAL_TOLERANCE = 1e-12
MAX_ITERATIONS = 30
#: The trim is refused when its residual stays above this after MAX_ITERATIONS.
TRIM_TOLERANCE = 1e-9
#: The finite-difference steps: of the Newton Jacobian, and of the linear model (per state and input).
JACOBIAN_STEP = 1e-6
LINEARIZATION_STEP = 1e-5
#: The pitch a trim may be asked for (rad): +-60 deg, well inside the Euler-angle singularity.
PITCH = Range(-np.pi / 3, np.pi / 3, "rad", "+-60 deg, well away from the Euler-angle singularity at +-90 deg")
#: The fully submerged depth range starts one diameter down: the buoyancy changes above half a diameter.
SUBMERGED = "fully submerged (one hull diameter down) and within the rated depth"


class Unknowns(Fields):
    """The unknowns of the trim's Newton iteration: the thrusts (N, in the order of INPUT_NAMES) and the heave
    velocity w through the water (m/s)."""

    THRUSTS = len(INPUT_NAMES)
    W = 1


UNKNOWNS = Layout.of("trim unknowns", Unknowns)
_UNKNOWN_THRUSTS = UNKNOWNS.slice("THRUSTS")


def _state_field(field: State, doc: str) -> property:
    """A read-only attribute of a Trim: its state's entry ``field``."""
    index = int(field)
    return property(lambda self: self.state[index], doc=doc)

@dataclasses.dataclass(frozen=True, slots=True)
class Trim:
    """Steady straight level flight: the thrusts (N, port, starboard, fore, aft), the 12-state ``state``
    (its pitch ``theta``, surge ``u`` and heave ``w`` through the water, ``depth`` and ``heading`` read
    from it), ``current`` (NED, m/s) and ``residual``, the largest |entry| of the velocity derivatives of
    eq. (4) and of the depth rate at the trim (m/s^2, rad/s^2, m/s)."""

    thrusts: tuple[float, float, float, float]
    state: tuple[float, ...]
    current: tuple[float, float, float]
    residual: float

    theta = _state_field(State.THETA, "pitch of the trim (rad)")
    u = _state_field(State.U, "surge through the water (m/s)")
    w = _state_field(State.W, "heave through the water (m/s)")
    depth = _state_field(State.Z, "depth (m)")
    heading = _state_field(State.PSI, "heading (rad)")

    @property
    def state_vector(self) -> np.ndarray:
        """The trim state as an array (12,), in the order of :data:`STATE_NAMES`."""
        return np.array(self.state)

    @property
    def thrust_vector(self) -> np.ndarray:
        """The trim thrusts as an array (4,), in the order of :data:`INPUT_NAMES`."""
        return np.array(self.thrusts)


class _Plant:
    """The 12-state derivative of the compiled plant, with the thrust as delivered (no lag, no clipping)."""

    def __init__(self, vehicle: Vehicle, current: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.params = pack_vehicle(vehicle)
        self.limits = max_force(self.params).copy()
        self.current_times = np.zeros(1)
        self.current_velocities = np.asarray(current, dtype=float).reshape(1, 3).copy()
        self.efficiency = np.ones(4)
        self.state = np.zeros(STATE_SIZE)
        self.work = np.zeros((4, STATE_SIZE))
        self.out = np.zeros(STATE_SIZE)

    def __call__(self, x: np.ndarray, thrust: np.ndarray) -> np.ndarray:
        self.state[POSE_AND_VELOCITY_SLOTS] = x
        self.state[THRUST_SLOTS] = thrust  # the lag's state, read as the force by thrusters with a lag
        delivered = np.array(thrust, dtype=float)  # the force of thrusters without a lag
        state_derivative(0.0, self.state, delivered, self.efficiency, self.current_times, self.current_velocities,
                         self.params, self.work, self.out)
        return self.out[POSE_AND_VELOCITY_SLOTS].copy()


def _number(name: str, value, source: str) -> float:
    """``value`` as a float when it is a finite real number (not a bool); else InputError naming it."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
            or not abs(value) <= sys.float_info.max:  # NaN, inf and an int past a float's range fail
        raise InputError([f"{name} = {describe_value(value)}: must be a finite number"], source=source)
    return float(value)


def _checked_vehicle(vehicle, source: str) -> Vehicle:
    if not isinstance(vehicle, Vehicle):
        raise InputError([f"vehicle = {describe_value(vehicle)}: must be a maresim Vehicle (a loaded mission's "
                          f".vehicle, or maresim.model.vehicle_file.load_vehicle)"], source=source)
    return vehicle


def _current(current: Sequence[float]) -> tuple[float, float, float]:
    try:
        values = np.asarray(current, dtype=float)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int past a float's range
        values = np.full(1, np.nan)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise InputError([f"current = {describe_value(current)}: must be 3 finite numbers (north, east, down; m/s)"])
    return tuple(float(c) for c in values)


def _trim_problems(vehicle: Vehicle, u: float, depth: float, pitch: float, heading: float) -> list[str]:
    speed = Range(0.0, vehicle.limits.top_speed, "m/s", "from rest to the vehicle's top speed (limits.top_speed)")
    depths = Range(vehicle.vehicle.diameter, vehicle.limits.rated_depth, "m", SUBMERGED)
    headings = Range(-2.0 * np.pi, 2.0 * np.pi, "rad", "one turn either way")
    problems = [speed.problem("u", u), depths.problem("depth", depth), PITCH.problem("pitch", pitch),
                headings.problem("heading", heading)]
    return [problem for problem in problems if problem]


def trim(vehicle: Vehicle, u: float = 1.0, depth: float = 10.0, current: Sequence[float] = (0.0, 0.0, 0.0), *,
         pitch: float = 0.0, heading: float = 0.0) -> Trim:
    """The trim of steady straight level flight at surge ``u`` (m/s through the water), ``depth`` (m),
    pitch ``pitch`` (rad, default 0), roll 0, heading ``heading`` (rad), in a uniform ``current`` (NED, m/s).

    Solves for the four thrusts and the heave velocity w (5 unknowns) that zero the velocity part of
    the 12-state derivative (eq. 4, 6 equations) and the depth rate (1), by Newton's method with a
    central-difference Jacobian. Raises InputError for a speed, depth or pitch out of range, a trim that
    needs more thrust than a thruster has, or one that does not converge (residual above 1e-9).
    """
    _checked_vehicle(vehicle, "trim")
    u, depth, pitch, heading = (_number(name, value, "trim") for name, value in
                                (("u", u), ("depth", depth), ("pitch", pitch), ("heading", heading)))
    current = _current(current)
    problems = _trim_problems(vehicle, u, depth, pitch, heading)
    if problems:
        raise InputError(problems, source="trim")
    plant = _Plant(vehicle, current)
    state = np.zeros(len(STATE_NAMES))
    state[State.Z], state[State.THETA], state[State.PSI], state[State.U] = depth, pitch, heading, u

    def residual(unknowns: np.ndarray) -> np.ndarray:
        x = state.copy()
        x[State.W] = unknowns[Unknowns.W]
        rate = plant(x, unknowns[_UNKNOWN_THRUSTS])
        return np.concatenate([rate[VELOCITY], rate[DEPTH_RATE:DEPTH_RATE + 1]])

    unknowns = np.zeros(UNKNOWNS.size)  # the four thrusts and w
    value = residual(unknowns)
    for _ in range(MAX_ITERATIONS):
        if np.abs(value).max() <= RESIDUAL_TOLERANCE:
            break
        jacobian = central_jacobian(residual, unknowns, JACOBIAN_STEP)
        unknowns = unknowns - np.linalg.lstsq(jacobian, value, rcond=None)[0]
        value = residual(unknowns)
    worst = float(np.abs(value).max())
    if not worst <= TRIM_TOLERANCE:
        raise InputError([f"trim at u = {u!r} m/s, depth = {depth!r} m, pitch = {pitch!r} rad: did not converge "
                          f"(residual {worst:.3g} after {MAX_ITERATIONS} Newton iterations, allowed <= "
                          f"{TRIM_TOLERANCE:g}): no steady level flight with roll 0 exists for this vehicle there"],
                         source="trim")
    thrusts = unknowns[_UNKNOWN_THRUSTS]
    over = [f"{name} thrust {force:.4g} N: beyond max_force {limit:g} N" for name, force, limit
            in zip(THRUSTER_NAMES, thrusts, plant.limits) if abs(force) > limit]
    if over:
        raise InputError([f"trim at u = {u!r} m/s, depth = {depth!r} m, pitch = {pitch!r} rad needs more thrust "
                          f"than the thrusters have ({'; '.join(over)})"], source="trim")
    state[State.W] = unknowns[Unknowns.W]
    return Trim(thrusts=tuple(float(f) for f in thrusts), state=tuple(float(s) for s in state), current=current,
                residual=worst)


def central_jacobian(function, point: np.ndarray, step: float) -> np.ndarray:
    """d function / d point by 2 D(h) - D(2h), D the central difference of step h (module docstring):
    second-order accurate on smooth terms and on the |v| v terms of the damping at v = 0."""
    point = np.asarray(point, dtype=float)
    columns = []
    for offset in np.eye(point.size) * step:
        near = (function(point + offset) - function(point - offset)) / (2.0 * step)
        far = (function(point + 2.0 * offset) - function(point - 2.0 * offset)) / (4.0 * step)
        columns.append(2.0 * near - far)
    return np.column_stack(columns)


def linearize(vehicle: Vehicle, trim: Trim, *, step: float = LINEARIZATION_STEP, name: str | None = None):
    """The plant linearised about ``trim``: a ``control.StateSpace`` x_dot = A x + B f, y = x, in deviations
    from the trim, with the states :data:`STATE_NAMES`, the inputs :data:`INPUT_NAMES` (thrust as
    delivered, N) and the 12 states as outputs; A and B by central differences of the compiled plant."""
    _checked_vehicle(vehicle, "linearize")
    if not isinstance(trim, Trim):
        raise InputError([f"trim = {describe_value(trim)}: must be a Trim (what maresim.linear.trim returns)"],
                         source="linearize")
    if isinstance(step, (bool, np.bool_)) or not isinstance(step, numbers.Real) or not 0.0 < step <= 1e-2:
        raise InputError([f"step = {describe_value(step)}: must be in (0, 0.01] (a finite-difference step)"],
                         source="linearize")
    _checked_name(name, "linearize")
    plant = _Plant(vehicle, trim.current)
    x0, f0 = trim.state_vector, trim.thrust_vector
    a = central_jacobian(lambda x: plant(x, f0), x0, step)
    b = central_jacobian(lambda f: plant(x0, f), f0, step)
    outputs = len(STATE_NAMES)  # y = x
    return control.ss(a, b, np.eye(outputs), np.zeros((outputs, len(INPUT_NAMES))), states=list(STATE_NAMES), inputs=list(INPUT_NAMES),
                      outputs=list(STATE_NAMES), name=name or f"{vehicle.name}_linear")


def _checked_name(name, source: str) -> None:
    if name is not None and not isinstance(name, str):
        raise InputError([f"name = {describe_value(name)}: must be a string (the system's name) or None"],
                         source=source)


def plant_system(vehicle: Vehicle, current: Sequence[float] = (0.0, 0.0, 0.0), *, name: str | None = None):
    """The nonlinear plant as a ``control.NonlinearIOSystem``: the 12 states, the four thrust commands as
    inputs (clipped to each thruster's max_force, as maresim does; delivered without lag), the states as
    outputs, in a uniform ``current`` (NED, m/s). A thrust input that is not finite (NaN, inf, or what
    python-control interpolates from them) raises InputError naming the time: the ODE solver would otherwise
    shrink its step forever on the NaN derivative (``input_output_response`` never returned)."""
    _checked_vehicle(vehicle, "plant_system")
    _checked_name(name, "plant_system")
    plant = _Plant(vehicle, _current(current))

    def update(t, x, f, params):
        thrust = np.asarray(f, dtype=float)
        if not np.isfinite(thrust).all():
            raise InputError([f"the thrust input at t = {t!r} s is {thrust.tolist()!r}: must be 4 finite numbers "
                              f"(N: {', '.join(INPUT_NAMES)}); check the inputs given to python-control (U)"],
                             source=name or vehicle.name)
        return plant(np.asarray(x, dtype=float), np.clip(thrust, -plant.limits, plant.limits))

    return control.nlsys(update, None, states=list(STATE_NAMES), inputs=list(INPUT_NAMES),
                         outputs=list(STATE_NAMES), name=name or vehicle.name)
