"""The vertical modes a leg may fly, each one :class:`~maresim.control.mode.Mode`; a mode's code is its
position in :data:`VERTICAL`.

Every kernel has the argument order ``(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work,
out, external)`` and returns ``(z_ref, theta_ref, w_ref, q_ref, track, V)`` (NaN where the mode has no such
reference): with ``track`` TRACK_HEAVE_AND_PITCH or TRACK_PITCH the loop passes (w_ref, q_ref) to the
vertical velocity controller of eq. (12), once for every mode (so that its code is compiled once); with
THRUST_SET the mode wrote the fore and aft thrust into ``out`` itself and V is its Lyapunov function.
- ``velocity``: the leg's (w, q) to the vertical velocity controller (eq. 12);
- ``heave``: the leg's w, the pitch held by its PI loop (eq. 37-38);
- ``depth``: controller 2 (PI outer loops, eq. 34-38) or controller 1 (backstepping, eq. 15-33);
- ``pitch``: the pitch alone, the heave error left out of eq. (12);
- ``external``: (w, q) from the caller of a Simulation; with ``control = "thrust"`` the loop takes the
  caller's thrusts and skips the mode;
- ``yoyo``: climb and dive between two depths at a pitch magnitude (:mod:`maresim.control.yoyo`);
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import generated_switch, inline_kernel
from ..layout import Layout
from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .leg_blocks import External, Memory, VerticalFields
from .mode import ExternalControl, Mode, registry_codes
from . import yoyo
from .vertical_position import (  # noqa: F401  (the track codes re-exported for the loop)
    THRUST_SET, TRACK_HEAVE_AND_PITCH, TRACK_PITCH, backstepping_thrust, depth_reference, pitch_only_thrust,
    pitch_reference,
)


@_record
class VerticalVelocity:
    """Direct references for the vertical velocity controller: heave w (m/s) and pitch rate q (rad/s)."""

    mode: Literal["velocity"] = "velocity"
    w: Real
    q: Real


@_record
class VerticalHeave:
    """Heave at w (m/s, positive down) with the pitch held at pitch_deg."""

    mode: Literal["heave"] = "heave"
    w: Real
    pitch_deg: Real = 0.0


#: The depth controllers a depth leg may name; the leg table stores the position in this tuple.
DEPTH_CONTROLLERS = ("pi", "backstepping")
BACKSTEPPING = DEPTH_CONTROLLERS.index("backstepping")


@_record
class VerticalDepth:
    """Hold a depth (m) and a pitch (deg) with the PI controller (the default) or backstepping."""

    mode: Literal["depth"] = "depth"
    depth: Real
    pitch_deg: Real = 0.0
    controller: Literal[DEPTH_CONTROLLERS] = "pi"


@_record
class VerticalPitch:
    """Control the pitch only (deg); the depth is left free."""

    mode: Literal["pitch"] = "pitch"
    pitch_deg: Real


@_record
class VerticalExternal:
    """References from the caller of a Simulation: w and q (``set_references``), or the fore and aft
    thrusts with ``control = "thrust"`` (``set_thrust``)."""

    mode: Literal["external"] = "external"
    control: ExternalControl = "velocity"


class VelocityLeg(VerticalFields):
    """The vertical velocity leg's fields (rad/s, m/s)."""

    Q_REF = 1
    W_REF = 1


class HeaveLeg(VerticalFields):
    """The heave leg's fields (rad, m/s)."""

    PITCH = 1
    W_REF = 1


class DepthLeg(VerticalFields):
    """The depth leg's fields (rad, m: NaN for the depth the leg starts at, the controller's code)."""

    PITCH = 1
    DEPTH = 1
    CONTROLLER = 1


class PitchLeg(VerticalFields):
    """The pitch leg's field (rad)."""

    PITCH = 1


VELOCITY_FIELDS = Layout.of("vertical velocity leg", VelocityLeg)
HEAVE_FIELDS = Layout.of("heave leg", HeaveLeg)
DEPTH_FIELDS = Layout.of("depth leg", DepthLeg)
PITCH_FIELDS = Layout.of("pitch leg", PitchLeg)
EXTERNAL_FIELDS = Layout("vertical external leg")


@inline_kernel
def velocity_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    return np.nan, np.nan, leg[VelocityLeg.W_REF], leg[VelocityLeg.Q_REF], TRACK_HEAVE_AND_PITCH, np.nan


@inline_kernel
def heave_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    q_ref, memory[Memory.INT_THETA] = pitch_reference(nav[State.THETA], leg[HeaveLeg.PITCH], memory[Memory.INT_THETA],
                                                      dt, ctrl)
    return np.nan, leg[HeaveLeg.PITCH], leg[HeaveLeg.W_REF], q_ref, TRACK_HEAVE_AND_PITCH, np.nan


@inline_kernel
def depth_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    z, theta, pitch = nav[State.Z], nav[State.THETA], leg[DepthLeg.PITCH]
    depth = leg[DepthLeg.DEPTH] if not np.isnan(leg[DepthLeg.DEPTH]) else memory[Memory.START_DEPTH]
    if leg[DepthLeg.CONTROLLER] == BACKSTEPPING:
        v = backstepping_thrust(nav[6:12], cphi, sphi, cth, sth, z, depth, theta, pitch, vehicle, ctrl, work, out)
        return depth, pitch, np.nan, np.nan, THRUST_SET, v
    w_ref, memory[Memory.INT_Z] = depth_reference(z, depth, theta, pitch, memory[Memory.INT_Z], dt, ctrl)
    q_ref, memory[Memory.INT_THETA] = pitch_reference(theta, pitch, memory[Memory.INT_THETA], dt, ctrl)
    return depth, pitch, w_ref, q_ref, TRACK_HEAVE_AND_PITCH, np.nan


@inline_kernel
def pitch_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    return pitch_only_thrust(leg[PitchLeg.PITCH], nav, memory, dt, ctrl)


@inline_kernel
def external_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    return np.nan, np.nan, external[External.W], external[External.Q], TRACK_HEAVE_AND_PITCH, np.nan


def _pitch(part) -> float:
    return math.radians(part.pitch_deg)


VERTICAL = (
    Mode(name="velocity", record=VerticalVelocity, fields=VELOCITY_FIELDS, kernel=velocity_thrust,
         gains_section="velocity_vertical", pack=lambda part: {"W_REF": part.w, "Q_REF": part.q}),
    Mode(name="heave", record=VerticalHeave, fields=HEAVE_FIELDS, kernel=heave_thrust, metrics=("pitch",),
         gains_section="pitch_pi", pack=lambda part: {"W_REF": part.w, "PITCH": _pitch(part)}),
    Mode(name="depth", record=VerticalDepth, fields=DEPTH_FIELDS, kernel=depth_thrust, metrics=("depth", "pitch"),
         gains_section="depth_pi", pack=lambda part: {"DEPTH": part.depth, "PITCH": _pitch(part),
                                                      "CONTROLLER": DEPTH_CONTROLLERS.index(part.controller)}),
    Mode(name="pitch", record=VerticalPitch, fields=PITCH_FIELDS, kernel=pitch_thrust, metrics=("pitch",),
         gains_section="pitch_pi", pack=lambda part: {"PITCH": _pitch(part)}),
    Mode(name="external", record=VerticalExternal, fields=EXTERNAL_FIELDS, kernel=external_thrust,
         gains_section="velocity_vertical", pack=lambda part: {}),
    yoyo.MODE,
)
VERTICAL_CODES = registry_codes(VERTICAL)
VERTICAL_MODES = tuple(VERTICAL_CODES)
BY_NAME = {mode.name: mode for mode in VERTICAL}
#: What a leg without a vertical part flies: hold the depth it starts at, level, with the PI controller.
DEFAULT_VERTICAL = ("depth", {"DEPTH": math.nan, "PITCH": 0.0, "CONTROLLER": float(DEPTH_CONTROLLERS.index("pi"))})

#: ``vertical_thrust(code, nav, leg, memory, ...)``: the kernel of vertical mode ``code``. Inlined into the controllers'
#: tick (only the active mode's code runs): as a call it took and dropped a reference on each of its eight arrays
#: every tick, and the loop's tick ran 18 % slower (the endurance mission on fixes, 0.85 against 1.04 us).
vertical_thrust = generated_switch(
    "vertical_thrust", tuple(mode.kernel for mode in VERTICAL),
    ("nav", "leg", "memory", "dt", "vehicle", "ctrl", "cphi", "sphi", "cth", "sth", "work", "out", "external"),
    inline=True)
