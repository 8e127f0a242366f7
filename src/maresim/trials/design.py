"""Trials worth flying (issue 21, section 4): the manoeuvre missions that make a vehicle's coefficients identifiable.

:func:`design_trials` scales five manoeuvres to a vehicle (its top speed, its thrusters, its buoyancy and its
gains) and returns them as :class:`TrialDesign` records, each a mission file of existing modes only:

=================  ==================================================================  ===========================
trial              manoeuvre (modes)                                                   identifies (vehicle keys)
=================  ==================================================================  ===========================
``surge_steps``    steps of u_ref from 0.2 to 0.8 of the top speed and back to rest,   X_u, X_uu, X_udot
                   at a held heading and depth (``heading``, the stop ``velocity``;
                   vertical ``depth``)
``yaw_zigzag``     heading steps of +-20 deg at 0.6 of the top speed (``heading``)     N_r, N_rr, N_rdot (Y_v,
                                                                                       Y_vv, Y_uv weakly)
``heave_steps``    hovering heave steps up and down with the pitch held level          Z_w, Z_ww, Z_wdot,
                   (vertical ``heave``, horizontal ``velocity`` u = r = 0)             net_buoyancy
``pitch_steps``    hovering pitch steps at a held depth (vertical ``depth`` with       M_q, M_qq, M_qdot,
                   ``pitch_deg``)                                                      center_of_gravity (z)
``heave_at_speed`` heave steps at 0.7 of the top speed, or slower where the pitch      Z_uw, Z_w, Z_ww
                   could not be held (``heave`` with ``velocity``)
=================  ==================================================================  ===========================

Eq. (4)'s rows decouple along the thruster pairs of the paper's section III at small roll: surge from the stern
pair's sum, yaw from its difference, heave and pitch from the vertical pair. A steady speed gives one point of the
damping curve d(u) = -(X_u u + X_uu u|u|); several speeds separate the linear from the quadratic term, and the
accelerations between them the added mass. A thruster pair's delivered-thrust gain is confounded with the damping
of its axes at steady state (a gain g and damping scaled by g fly the same there); the transients separate them
through the mass, which the file's rigid body fixes, so a gain is determined with its axes' damping (and the
buoyancy), but not with the axis's added mass free as well (docs/trials.md, "How well it does").

No mode of maresim commands a raw thrust from a mission file (``external`` legs hold it at zero in ``fly``), so
every manoeuvre is a step of a controller's reference: the vehicle's own controllers fly it, as at sea.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import tomli_w

from ..control.gains import Gains, load_gains
from ..errors import InputError
from ..mission.loading import load_mission
from ..model.vehicle import VERTICAL_PAIR, Vehicle
from ..model.vehicle_file import builtin_vehicles, gains_path_for, load_vehicle, resolve_vehicle_path

#: The file of the designs' summary written beside the missions (and its README).
DESIGN_JSON, README_NAME = "design.json", "README.md"

#: The surge steps' speeds as fractions of the top speed, up and then down (the last leg brakes to rest). Not up
#: to the top speed: there the allocation gives the stern pair's common mode up to keep its differential (yaw),
#: and a plant less damped than the model runs away in yaw at the top step.
SURGE_FRACTIONS = (0.2, 0.35, 0.5, 0.65, 0.8, 0.5, 0.0)
#: The zig-zag's speed (fraction of the top speed), its heading steps (deg) and their number.
ZIGZAG_SPEED, ZIGZAG_HEADING_DEG, ZIGZAG_STEPS = 0.6, 20.0, 8
#: The heave at speed's surge speed (fraction of the top speed; less for a vehicle that cannot hold its pitch).
HEAVE_AT_SPEED = 0.7
#: Heave steps as fractions of the heave amplitude, in order (up and down, so that the depth comes back).
HEAVE_FRACTIONS = (0.0, 0.5, -0.5, 1.0, -1.0, 0.0)
#: Pitch steps as fractions of the pitch amplitude.
PITCH_FRACTIONS = (0.0, 0.5, -0.5, 1.0, -1.0, 0.0)
#: The largest heave speed (m/s) and pitch (deg) the designs ask for; less when the vehicle cannot hold them.
MAX_HEAVE, MAX_PITCH_DEG = 0.3, 20.0
#: The share of the vertical pair's force (or moment) a hovering step may use, leaving the rest to the controller.
THRUST_SHARE = 0.6
#: The smallest heave speed (m/s) and pitch (deg) worth a trial: below them the vehicle cannot hover-manoeuvre.
MIN_HEAVE, MIN_PITCH_DEG = 0.05, 5.0
#: How long each step is held (s): surge steps at least this (longer for a slow vehicle), the others fixed.
SURGE_HOLD_MIN, SURGE_HOLD_MAX, ZIGZAG_HOLD, HEAVE_HOLD, PITCH_HOLD = 20.0, 60.0, 15.0, 12.0, 15.0
#: The depth every trial starts at and holds (m), at most half the rated depth.
TRIAL_DEPTH = 10.0


@dataclasses.dataclass(frozen=True)
class TrialDesign:
    """One manoeuvre: its ``name`` (the mission's and its file's), what it is (``manoeuvre``), the vehicle
    file's keys it ``identifies``, a ``note`` on what it cannot, its ``duration`` (s, the legs' times), and
    ``mission``, the mission file's contents (a dict, as tomllib reads it; ``vehicle`` a built-in's name or an
    absolute path)."""

    name: str
    manoeuvre: str
    identifies: tuple[str, ...]
    note: str
    duration: float
    mission: dict[str, Any]

    def header(self) -> str:
        """The comment lines at the head of its mission file."""
        return (f"# Trial {self.name} (maresim trials design, issue 21): {self.manoeuvre}\n"
                f"# Identifies: {', '.join(self.identifies)}. {self.note}\n"
                f"# Takes {self.duration:.0f} s (the legs' times).\n")

    def toml(self, vehicle: str | None = None) -> str:
        """The mission file's text: the header, then the mission (its ``vehicle`` replaced by ``vehicle``)."""
        mission = self.mission if vehicle is None else {**self.mission, "vehicle": vehicle}
        lines = [f"{key} = {_value(value)}" for key, value in mission.items() if not isinstance(value, (dict, list))]
        lines += ["", "[start]", *(f"{key} = {_value(value)}" for key, value in mission["start"].items())]
        for leg in mission["legs"]:
            lines += ["", "[[legs]]", *(f"{key} = {_value(value)}" for key, value in leg.items())]
        return self.header() + "\n".join(lines) + "\n"

    def summary(self) -> dict[str, Any]:
        """Its entry in design.json."""
        return {"file": f"{self.name}.toml", "manoeuvre": self.manoeuvre, "identifies": list(self.identifies),
                "note": self.note, "duration_s": self.duration,
                "legs": [{"name": leg["name"], "vertical": leg["vertical"], "horizontal": leg["horizontal"],
                          "time_s": leg["until"]["time"]} for leg in self.mission["legs"]]}


def _value(value: Any) -> str:
    """``value`` (a string, number, list or table of them) as TOML, lists and tables inline."""
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{key} = {_value(item)}" for key, item in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(map(_value, value)) + "]"
    return tomli_w.dumps({"v": value})[4:].strip()


def design_trials(vehicle: str | os.PathLike[str] = "mares", out_dir: str | os.PathLike[str] | None = None, *,
                  time_scale: float = 1.0) -> list[TrialDesign]:
    """The trials worth flying with ``vehicle`` (a built-in's name or a vehicle file, with its gains file beside
    it), scaled to it; each step held ``time_scale`` times its designed time. With ``out_dir`` (created), each is
    written there as ``<name>.toml`` (validated), with ``design.json`` and ``README.md`` listing what each
    identifies and how long it takes. Bad input (unknown vehicle, ``out_dir`` a file, a vehicle too weak to
    hover-manoeuvre) raises InputError."""
    if isinstance(time_scale, bool) or not isinstance(time_scale, (int, float)) or not (
            math.isfinite(time_scale) and 0.05 <= time_scale <= 20.0):
        raise InputError([f"time_scale = {time_scale!r}: must be a number in [0.05, 20]"], source="design_trials")
    name = os.fspath(vehicle)
    path = resolve_vehicle_path(name if name in builtin_vehicles() else Path(name))
    target = None if out_dir is None else _checked_out_dir(Path(out_dir))
    model = load_vehicle(path)
    gains_path = gains_path_for(path)
    if not gains_path.exists():
        raise InputError([f"vehicle {name!r}: the controller gains file is missing: looked for {gains_path} (every "
                          f"vehicle file needs its <vehicle>.gains.toml beside it: the trials are flown by its "
                          f"controllers)"], source="design_trials")
    gains = load_gains(gains_path)
    reference = name if name in builtin_vehicles() else str(path.resolve())
    designs = [build(reference, model, gains, time_scale) for build in _DESIGNS]
    if target is not None:
        _write(designs, target, reference if name in builtin_vehicles() else os.path.relpath(path.resolve(), target))
    return designs


def _checked_out_dir(target: Path) -> Path:
    if target.exists() and not target.is_dir():
        raise InputError(["is a file; expected a folder for the trials' missions (a new one, or one to write them "
                          "into)"], source=str(target))
    return target


def _write(designs: list[TrialDesign], target: Path, vehicle: str) -> None:
    """Write each design's mission file into ``target``, check it as ``maresim validate`` does, then the index."""
    try:
        target.mkdir(parents=True, exist_ok=True)
        for design in designs:
            mission_path = target / f"{design.name}.toml"
            mission_path.write_text(design.toml(vehicle), encoding="utf-8")
            load_mission(mission_path)
        (target / DESIGN_JSON).write_text(json.dumps({"vehicle": vehicle, "trials": {
            design.name: design.summary() for design in designs}}, indent=2) + "\n", encoding="utf-8")
        (target / README_NAME).write_text(_readme(designs, vehicle), encoding="utf-8")
    except OSError as exc:
        raise InputError([f"cannot write the trials there: {exc.strerror or exc}"], source=str(target)) from None


def _readme(designs: list[TrialDesign], vehicle: str) -> str:
    lines = [f"# Trials worth flying with {vehicle} (maresim trials design)", "",
             "Fly each at sea, log attitude, rates, depth, DVL velocity, position fixes and the thrust commands, "
             "then `maresim identify` (docs/trials.md).", "",
             "| mission | manoeuvre | identifies | takes |", "|---|---|---|---|"]
    lines += [f"| {d.name}.toml | {d.manoeuvre} | {', '.join(d.identifies)} | {d.duration:.0f} s |" for d in designs]
    total = sum(design.duration for design in designs)
    return "\n".join(lines + ["", f"All {len(designs)} take {total:.0f} s ({total / 60:.1f} min).", ""])


def _mission(name: str, vehicle: str, model: Vehicle, legs: list[dict[str, Any]], u0: float = 0.0
             ) -> tuple[dict[str, Any], float]:
    """A trial's mission (starting at rest, or at ``u0``, at the trial depth, heading north) and its duration."""
    duration = round(sum(leg["until"]["time"] for leg in legs), 3)
    return {"name": name, "vehicle": vehicle, "seed": 0, "max_time": round(duration + 5.0, 3),
            "start": {"position": [0.0, 0.0, _depth(model)], "attitude_deg": [0.0, 0.0, 0.0],
                      "velocity": [u0, 0.0, 0.0]},
            "legs": legs}, duration


def _depth(model: Vehicle) -> float:
    return min(TRIAL_DEPTH, 0.5 * model.limits.rated_depth)


def _leg(name: str, vertical: dict[str, Any], horizontal: dict[str, Any], time: float) -> dict[str, Any]:
    return {"name": name, "vertical": vertical, "horizontal": horizontal, "until": {"time": round(time, 3)}}


def _speed(model: Vehicle, fraction: float) -> float:
    return round(fraction * model.limits.top_speed, 3)


def _surge_hold(model: Vehicle, u: float) -> float:
    """How long a surge step is held: three open-loop time constants (m - X_udot) / d'(u) at ``u``, within
    [SURGE_HOLD_MIN, SURGE_HOLD_MAX] s, to the second."""
    slope = -model.damping.linear.X_u - 2.0 * model.damping.quadratic.X_uu * abs(u)
    inertia = model.rigid_body.mass - model.added_mass.X_udot
    tau = inertia / slope if slope > 0 else math.inf
    return float(round(min(max(3.0 * tau, SURGE_HOLD_MIN), SURGE_HOLD_MAX)))


def surge_steps(vehicle: str, model: Vehicle, gains: Gains, time_scale: float) -> TrialDesign:
    hold = _surge_hold(model, SURGE_FRACTIONS[0] * model.limits.top_speed) * time_scale
    depth = {"mode": "depth", "depth": _depth(model)}
    legs = [_leg(f"u{index}", depth, {"mode": "heading", "heading_deg": 0.0, "u": _speed(model, fraction)}
                 if fraction > 0 else {"mode": "velocity", "u": 0.0, "r": 0.0}, hold)
            for index, fraction in enumerate(SURGE_FRACTIONS)]
    mission, duration = _mission("surge_steps", vehicle, model, legs)
    speeds = ", ".join(f"{_speed(model, f):g}" for f in SURGE_FRACTIONS)
    return TrialDesign("surge_steps", f"surge steps u_ref = {speeds} m/s at {_depth(model):g} m, {hold:g} s each",
                       ("X_u", "X_uu", "X_udot"),
                       "The stern pair's thrust gain with the surge damping, not with X_udot free as well.",
                       duration, mission)


def yaw_zigzag(vehicle: str, model: Vehicle, gains: Gains, time_scale: float) -> TrialDesign:
    u = _speed(model, ZIGZAG_SPEED)
    depth = {"mode": "depth", "depth": _depth(model)}
    hold = ZIGZAG_HOLD * time_scale
    legs = [_leg("run_up", depth, {"mode": "heading", "heading_deg": 0.0, "u": u}, 2 * hold)]
    legs += [_leg(f"zig{index}", depth, {"mode": "heading", "heading_deg": ZIGZAG_HEADING_DEG * (-1) ** index,
                                         "u": u}, hold) for index in range(ZIGZAG_STEPS)]
    mission, duration = _mission("yaw_zigzag", vehicle, model, legs)
    return TrialDesign("yaw_zigzag", f"heading steps +-{ZIGZAG_HEADING_DEG:g} deg at u = {u:g} m/s, {hold:g} s each "
                       f"(yaw rate up to heading.max_r_ref = {gains.heading.max_r_ref:g} rad/s)",
                       ("N_r", "N_rr", "N_rdot", "Y_v", "Y_vv", "Y_uv"),
                       "The sway terms only weakly (sway is not actuated: it follows the turn).", duration, mission)


def heave_amplitude(model: Vehicle) -> float:
    """The hovering heave speed (m/s) at which the heave damping -(Z_w w + Z_ww w^2) takes THRUST_SHARE of the
    vertical pair's force left after the net buoyancy (at most MAX_HEAVE); InputError below MIN_HEAVE."""
    capacity = sum(t.max_force for t in model.thrusters if t.name in VERTICAL_PAIR)
    spare = THRUST_SHARE * (capacity - abs(model.rigid_body.net_buoyancy))
    a, b = -model.damping.quadratic.Z_ww, -model.damping.linear.Z_w
    w = (-b + math.sqrt(b * b + 4 * a * spare)) / (2 * a) if spare > 0 and a > 0 else (spare / b if b > 0 else 0.0)
    if w < MIN_HEAVE:
        raise InputError([f"{model.name}: the vertical thrusters ({THRUST_SHARE:g} of their {capacity:g} N left "
                          f"after the net buoyancy of "
                          f"{model.rigid_body.net_buoyancy:g} N with a heave of {max(w, 0.0):.3f} m/s only; the "
                          f"hovering trials need at least {MIN_HEAVE:g} m/s"], source="design_trials")
    return round(min(w, MAX_HEAVE, 0.25 * model.limits.top_speed), 3)


def spare_moment(model: Vehicle) -> float:
    """The pitch moment (N m) a manoeuvre may ask of the vertical pair: THRUST_SHARE of what each thruster has
    left after its share of the net buoyancy, times its arm."""
    vertical = [t for t in model.thrusters if t.name in VERTICAL_PAIR]
    share = abs(model.rigid_body.net_buoyancy) / len(vertical)
    return THRUST_SHARE * sum(max(t.max_force - share, 0.0) * abs(t.position[0]) for t in vertical)


def heave_speed(model: Vehicle, w: float) -> float:
    """The surge speed (m/s) of the heave at speed: HEAVE_AT_SPEED of the top speed, or less where the Munk
    moment (Z_wdot - X_udot) u w of eq. (4)'s C_A at the heave ``w`` would take more than the spare moment."""
    munk = abs(model.added_mass.Z_wdot - model.added_mass.X_udot) * w
    return round(min(HEAVE_AT_SPEED * model.limits.top_speed, spare_moment(model) / munk if munk else math.inf), 3)


def pitch_amplitude(model: Vehicle) -> float:
    """The hovering pitch (deg) whose restoring moment W z_g sin(theta) takes at most THRUST_SHARE of the moment
    the vertical pair has left after the net buoyancy (at most MAX_PITCH_DEG); InputError below MIN_PITCH_DEG."""
    moment = spare_moment(model)
    lever = model.rigid_body.weight * (model.rigid_body.center_of_gravity[2] - model.rigid_body.center_of_buoyancy[2])
    ratio = moment / abs(lever) if lever else math.inf
    pitch = MAX_PITCH_DEG if ratio >= math.sin(math.radians(MAX_PITCH_DEG)) else math.degrees(math.asin(ratio))
    if pitch < MIN_PITCH_DEG:
        raise InputError([f"{model.name}: the vertical thrusters hold a hovering pitch of {pitch:.1f} deg only "
                          f"against the restoring moment W z_g = {abs(lever):g} N m; the pitch trial needs at "
                          f"least {MIN_PITCH_DEG:g} deg"], source="design_trials")
    return round(pitch, 1)


def heave_steps(vehicle: str, model: Vehicle, gains: Gains, time_scale: float) -> TrialDesign:
    w = heave_amplitude(model)
    hold = HEAVE_HOLD * time_scale
    still = {"mode": "velocity", "u": 0.0, "r": 0.0}
    legs = [_leg(f"w{index}", {"mode": "heave", "w": round(f * w, 3), "pitch_deg": 0.0}, still, hold)
            for index, f in enumerate(HEAVE_FRACTIONS)]
    mission, duration = _mission("heave_steps", vehicle, model, legs)
    return TrialDesign("heave_steps", f"hovering heave steps w_ref = +-{w / 2:g}, +-{w:g} m/s, pitch held level, "
                       f"{hold:g} s each", ("Z_w", "Z_ww", "Z_wdot", "net_buoyancy"),
                       "The vertical pair's thrust gain with the heave damping and the buoyancy.",
                       duration, mission)


def pitch_steps(vehicle: str, model: Vehicle, gains: Gains, time_scale: float) -> TrialDesign:
    pitch = pitch_amplitude(model)
    hold = PITCH_HOLD * time_scale
    still = {"mode": "velocity", "u": 0.0, "r": 0.0}
    legs = [_leg(f"theta{index}", {"mode": "depth", "depth": _depth(model), "pitch_deg": round(f * pitch, 2)},
                 still, hold) for index, f in enumerate(PITCH_FRACTIONS)]
    mission, duration = _mission("pitch_steps", vehicle, model, legs)
    return TrialDesign("pitch_steps", f"hovering pitch steps +-{pitch / 2:g}, +-{pitch:g} deg at a held depth of "
                       f"{_depth(model):g} m, {hold:g} s each", ("M_q", "M_qq", "M_qdot", "center_of_gravity"),
                       "The CG's height through the restoring moment W z_g sin(theta); its x is not excited.",
                       duration, mission)


def heave_at_speed(vehicle: str, model: Vehicle, gains: Gains, time_scale: float) -> TrialDesign:
    w = heave_amplitude(model)
    u = heave_speed(model, w)
    hold = HEAVE_HOLD * time_scale
    legs = [_leg("run_up", {"mode": "depth", "depth": _depth(model)}, {"mode": "velocity", "u": u, "r": 0.0},
                 _surge_hold(model, u) * time_scale)]
    legs += [_leg(f"w{index}", {"mode": "heave", "w": round(f * w, 3), "pitch_deg": 0.0},
                  {"mode": "velocity", "u": u, "r": 0.0}, hold) for index, f in enumerate(HEAVE_FRACTIONS)]
    mission, duration = _mission("heave_at_speed", vehicle, model, legs)
    return TrialDesign("heave_at_speed", f"heave steps w_ref = +-{w / 2:g}, +-{w:g} m/s at u = {u:g} m/s, {hold:g} s "
                       f"each", ("Z_uw", "Z_w", "Z_ww"),
                       "Body lift Z_uw |u| w against the hovering trial's Z_w, Z_ww.", duration, mission)


#: The designs, in the order they are written and flown.
_DESIGNS = (surge_steps, yaw_zigzag, heave_steps, pitch_steps, heave_at_speed)
#: Their names.
TRIAL_NAMES = tuple(build.__name__ for build in _DESIGNS)
