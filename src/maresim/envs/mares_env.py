"""The gymnasium environment ``maresim/Mares-v0``: a mission's external legs flown by an agent (docs/envs.md).

Built on the public API only: each episode is a :class:`maresim.Simulation` of the mission, the agent's action
goes to ``sim.set_references`` or ``sim.set_thrust``, one env step is ``frame_skip`` calls of ``sim.step()``,
and the observation is read from ``sim.state``.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

import maresim
from maresim.errors import InputError, MaresimError, SimulationError, describe_value
from maresim.flight.simulation import TRUE_STATE
from maresim.guidance.line import line_errors
from maresim.link.commands import CommandBounds
from maresim.mission.loading import LoadedMission
from maresim.model.state import POSE_AND_VELOCITY, State
from maresim.validation import LINE_LENGTH

#: The action kinds and, for each, the control an external part of the mission must have.
ACTION_CONTROLS = {"references": "velocity", "thrust": "thrust"}
#: The components of each action kind, in order, with their units.
ACTION_NAMES = {"references": ("u_ref", "r_ref", "w_ref", "q_ref"),
                "thrust": ("port", "starboard", "fore", "aft")}
ACTION_UNITS = {"references": ("m/s", "rad/s", "m/s", "rad/s"), "thrust": ("N", "N", "N", "N")}
#: The observation, declared once: (name, unit, low, high) of each component, in order (docs/envs.md). The
#: bounds are those the physics or the definition gives: the zyx Euler pitch lies in [-pi/2, pi/2] (the
#: simulation stops the run before it reaches +-90 deg), the heading error is wrapped to [-pi, pi); the rest are
#: unbounded. The path errors are measured from the env's ``line``, and are 0 without one.
OBSERVATION = (
    ("x", "m", -math.inf, math.inf), ("y", "m", -math.inf, math.inf), ("z", "m", -math.inf, math.inf),
    ("phi", "rad", -math.inf, math.inf), ("theta", "rad", -0.5 * math.pi, 0.5 * math.pi),
    ("psi", "rad", -math.inf, math.inf),
    ("u", "m/s", -math.inf, math.inf), ("v", "m/s", -math.inf, math.inf), ("w", "m/s", -math.inf, math.inf),
    ("p", "rad/s", -math.inf, math.inf), ("q", "rad/s", -math.inf, math.inf), ("r", "rad/s", -math.inf, math.inf),
    ("cross_track", "m", -math.inf, math.inf), ("along_track", "m", -math.inf, math.inf),
    ("heading_error", "rad", -math.pi, math.pi),
)
OBSERVATION_NAMES = tuple(name for name, _, _, _ in OBSERVATION)
OBSERVATION_UNITS = {name: unit for name, unit, _, _ in OBSERVATION}
#: The position of each component in the observation vector.
OBSERVATION_INDEX = {name: index for index, name in enumerate(OBSERVATION_NAMES)}
#: What the observation's x ... r are (``observe``): what the vehicle's controllers read (sim.state.measured), the
#: default, or the true state (a privileged observation, not flyable on the vehicle).
OBSERVE = ("measured", "true")
#: The navigation state (sim.state's x ... r, the plant's pose and velocity, in its order) and the path errors,
#: the two parts of OBSERVATION_NAMES.
NAVIGATION_NAMES = OBSERVATION_NAMES[:len(POSE_AND_VELOCITY)]
PATH_NAMES = OBSERVATION_NAMES[len(POSE_AND_VELOCITY):]
#: The observation's x, y and psi (its first part is in the plant's order), as plain ints: an IntEnum member
#: costs a lookup on every step.
_X, _Y, _PSI = int(State.X), int(State.Y), int(State.PSI)
CROSS_TRACK = OBSERVATION_INDEX["cross_track"]
#: What render() draws, and the size of its image (pixels: height, width).
RENDER_MODES = ("rgb_array",)
RENDER_SIZE = (480, 960)
#: The default weight of the effort term of the reward.
EFFORT_WEIGHT = 0.1
#: The status of an episode that has not ended; "failed" is a run the integrator had to stop.
RUNNING = "running"
FAILED = "failed"

Reward = Callable[[np.ndarray, np.ndarray, dict], float]


def open_water(action: str = "references", *, max_time: float = 300.0, positioning: bool = False,
               depth: float = 5.0) -> dict:
    """A mission (as a dict) with one leg whose horizontal and vertical parts are both external, with the control
    ``action`` needs: MARES starts at rest at ``depth`` m heading north and flies until ``max_time`` s; with
    ``positioning``, on the paper's acoustic fixes (0.5 Hz, 1.5 m). The env's mission when none is given."""
    control = ACTION_CONTROLS.get(action, "velocity")
    data: dict[str, Any] = {
        "name": "open-water", "vehicle": "mares", "seed": 0, "max_time": max_time,
        "start": {"position": [0.0, 0.0, depth], "attitude_deg": [0.0, 0.0, 0.0]},
        "legs": [{"name": "agent", "horizontal": {"mode": "external", "control": control},
                  "vertical": {"mode": "external", "control": control}}]}
    if positioning:
        data["positioning"] = {"rate_hz": 0.5, "sigma": 1.5}
    return data


class MaresEnv(gymnasium.Env):
    """A maresim mission (MARES unless it names another vehicle) whose external legs take the agent's actions.

    ``mission``: a mission file's path, a dict with its structure, or a loaded mission (``maresim.load_mission``);
    default :func:`open_water` (one leg, both parts external). It is flown as written: legs that are not external
    fly their own modes (the action then has no effect on them), and it must have at least one external part, every
    one of them with the control the action kind needs (``velocity``, the default, for ``references``; ``thrust``
    for ``thrust``); otherwise it is refused with an InputError naming the mission. An episode is the mission's legs.

    ``action``:
      - ``"references"``: ``(u_ref, r_ref, w_ref, q_ref)``, surge (m/s), yaw rate (rad/s), heave (m/s, positive
        down), pitch rate (rad/s), in a Box bounded by the vehicle's top speed for u and w and the mission format's
        turn-rate range (+-1 rad/s) for r and q; passed to ``sim.set_references``, tracked by the paper's velocity
        controllers. On a leg with only one external part, the other part's pair of references has no effect.
      - ``"thrust"``: ``(port, starboard, fore, aft)`` thrusts (N), each bounded by that thruster's ``max_force``
        in the vehicle file; passed to ``sim.set_thrust``.
    An action outside the Box (or not 4 finite numbers) is refused with an InputError naming the component.

    Observation: a float64 vector of the 15 components of :data:`OBSERVATION`, whatever the options (docs/envs.md
    has the table): 0 ``x``, 1 ``y`` (m, north and east); 2 ``z`` depth (m, positive down); 3-5 ``phi, theta, psi``
    roll, pitch, yaw (rad; yaw as integrated, not wrapped); 6-8 ``u, v, w`` body velocities through the water
    (m/s); 9-11 ``p, q, r`` body rates (rad/s); 12-14 the path errors from ``line = [[x1, y1], [x2, y2]]``, measured
    from the observed position and yaw: ``cross_track`` (m, positive to the right of the line looking from point 1
    to point 2, as the line guidance of the paper), ``along_track`` (m from point 1 towards point 2),
    ``heading_error`` (rad, yaw minus the line's direction, wrapped to [-pi, pi)); all three 0 without a line.
    The Box is bounded where the physics bounds a component (pitch in [-pi/2, pi/2], the heading error in
    [-pi, pi]) and unbounded elsewhere.

    ``observe``: what 0-11 are. ``"measured"`` (the default): what the paper's controllers read at that tick,
    ``sim.state.measured``: x, y the Kalman estimate with ``[positioning]`` (else the true position), depth,
    attitude and rates with the noise and bias of ``[sensors]``, u, v, w the estimator's model with
    ``[positioning]`` (else the true ones): a policy trained on it can fly the vehicle; with neither
    ``[positioning]`` nor noise or bias in ``[sensors]`` it is the true state, bit for bit. ``"true"``: the true state, a privileged observation
    (for analysis or a teacher policy), which the vehicle cannot fly on.

    Reward: ``-(|cross_track| + effort_weight * sum((action / action_space.high)^2))`` per env step, from the
    observation after the step (no cross-track term without a ``line``); for ``thrust`` the effort term is
    ``sum(thrust_i^2 / max_force_i^2)``. ``reward=fn(obs, action, info) -> float`` replaces it.

    Termination: ``terminated`` when every leg is done (status ``"completed"``), on a supervisor abort
    (``"aborted"``), or when the integrator had to stop the run (``"failed"``: a non-finite or diverging state, the
    pitch at +-90 deg; ``info["message"]`` says why); ``truncated`` at the mission's ``max_time`` (``"time_limit"``).
    The simulation ends a run on the tick after its last state, so the last step takes that one tick, does not
    move the vehicle and observes the flight's last logged state again (``info["t"]`` its time).

    ``info``: ``t`` (s, the time of the state observed), ``status`` (``"running"`` until the end), ``message``
    (why an aborted or failed run ended, else None), ``leg`` (index of the active leg) and ``true_state`` (a dict of
    the true ``x ... r``), for analysis only: the true state is NOT in the observation.

    ``reset(seed=s)`` flies ``maresim.Simulation(mission, seed=s)``: the same seed and actions give the same
    observations bit for bit; ``reset()`` without a seed draws one from the env's generator. ``frame_skip``: control
    periods (0.01 s with the shipped gains) per env step, the action held over them.

    ``render_mode="rgb_array"``: ``render()`` returns an RGB image (uint8, RENDER_SIZE) of the episode so far, a plan
    view (north up, east right, with the line if any) and the depth over time, both of the TRUE state (a picture
    for people, not an observation). Without it, ``render()`` returns None.
    """

    metadata = {"render_modes": list(RENDER_MODES)}

    def __init__(self, mission: str | os.PathLike[str] | Mapping[str, Any] | LoadedMission | None = None, *,
                 action: str = "references", line: Sequence[Sequence[float]] | None = None, frame_skip: int = 1,
                 reward: Reward | None = None, effort_weight: float = EFFORT_WEIGHT,
                 render_mode: str | None = None, observe: str = "measured") -> None:
        if not isinstance(action, str) or action not in ACTION_CONTROLS:
            raise InputError([f"action = {describe_value(action)}: must be one of 'references' (u, r, w, q) or "
                              f"'thrust' (port, starboard, fore, aft)"], source="MaresEnv")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise InputError([f"render_mode = {describe_value(render_mode)}: must be None or 'rgb_array' (a plan "
                              f"and depth view as an RGB array)"], source="MaresEnv")
        if not isinstance(observe, str) or observe not in OBSERVE:
            raise InputError([f"observe = {describe_value(observe)}: must be 'measured' (what the vehicle's "
                              f"controllers read) or 'true' (the true state, not flyable)"], source="MaresEnv")
        self.action_kind = action
        self.observe = observe
        self.loaded = mission if isinstance(mission, LoadedMission) else maresim.load_mission(
            open_water(action) if mission is None else mission)
        self.source = str(self.loaded.path) if self.loaded.path is not None else f"mission {self.loaded.mission.name!r}"
        _check_external_parts(self.loaded, action, self.source)
        self.frame_skip = _whole_number("frame_skip", frame_skip, 1)
        self.effort_weight = _finite_number("effort_weight", effort_weight, minimum=0.0)
        if reward is not None and not callable(reward):
            raise InputError([f"reward = {describe_value(reward)}: must be a callable fn(obs, action, info) -> float"],
                             source="MaresEnv")
        self.reward_fn = reward
        self.line = None if line is None else _checked_line(line)
        self.render_mode = render_mode
        # an env step is frame_skip control periods of mission time: rendered in real time at this rate
        self.metadata = {**self.metadata,
                         "render_fps": 1.0 / (self.frame_skip * self.loaded.gains.loop.control_period)}
        self._track: list[tuple[float, float, float, float]] = []  # (t, x, y, z) true, when rendering

        high = _action_high(self.loaded, action)
        self.action_space = spaces.Box(low=-high, high=high, dtype=np.float64)
        self._high_list, self._low_list = self.action_space.high.tolist(), self.action_space.low.tolist()
        self.observation_space = spaces.Box(low=np.array([low for _, _, low, _ in OBSERVATION]),
                                            high=np.array([high for _, _, _, high in OBSERVATION]), dtype=np.float64)
        self.observation_names = OBSERVATION_NAMES
        self.sim: maresim.Simulation | None = None
        self._status = RUNNING
        self._message: str | None = None
        self._end_time: float | None = None

    # --- the gymnasium interface -------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """A new episode: the mission flown from its start with ``seed`` (drawn from the env's generator if None)."""
        if seed is not None:
            _whole_number("seed", seed, 0, source="MaresEnv.reset")
        super().reset(seed=seed)
        if options:
            raise InputError([f"options = {describe_value(options)}: MaresEnv takes no reset options (give the "
                              f"mission, line and action to the constructor)"], source="MaresEnv.reset")
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.sim = maresim.Simulation(self.loaded, seed=episode_seed)
        self._status, self._message, self._end_time = RUNNING, None, None
        self._settle()
        state = self.sim.state
        self._track = []
        self._record(state)
        return self._observation(state), self._info(state)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold ``action`` for ``frame_skip`` control periods; (observation, reward, terminated, truncated, info)."""
        sim = self.sim
        if sim is None:
            raise MaresimError("MaresEnv.step: call reset() first")
        if self._status != RUNNING:
            raise MaresimError(f"MaresEnv.step: the episode has ended ({self._status}); call reset()")
        values, listed = self._checked_action(action)
        if self.action_kind == "references":
            sim.set_references(u=listed[0], r=listed[1], w=listed[2], q=listed[3])
        else:
            sim.set_thrust(listed)  # four floats: set_thrust's fast path
        sim.step(self.frame_skip)
        self._settle()
        state = sim.state
        self._record(state)
        observation, info = self._observation(state), self._info(state)
        reward = self._reward(observation, values, listed, info)
        status = self._status
        return observation, reward, status in ("completed", "aborted", FAILED), status == "time_limit", info

    def render(self) -> np.ndarray | None:
        """With render_mode "rgb_array", the plan and depth view of the episode so far (true state) as an RGB array
        of shape RENDER_SIZE + (3,); None otherwise."""
        if self.render_mode is None:
            return None
        if self.sim is None:
            raise MaresimError("MaresEnv.render: call reset() first")
        return _picture(np.array(self._track), self.line)

    # --- the parts -----------------------------------------------------------------------------------------------

    def _settle(self) -> None:
        """Read how the run ended, once, when it has."""
        if self._status == RUNNING and self.sim.done:
            try:
                result = self.sim.result()
                self._status, self._message = result.status, result.message
            except SimulationError as error:
                result, self._status, self._message = error.partial, FAILED, str(error)
            # the tick that ends a run does not move the plant: the state observed is the log's last row's
            self._end_time = float(result.log["t"].iloc[-1]) if result is not None and len(result.log) else None

    def _record(self, state) -> None:
        if self.render_mode is not None:
            self._track.append((state.t, state.x, state.y, state.z))

    def _observation(self, state) -> np.ndarray:
        navigation = list(state.measured if self.observe == "measured" else state[TRUE_STATE])
        if self.line is not None:
            x1, y1, x2, y2 = self.line
            cross_track, along_track, _, psi_line = line_errors(navigation[_X], navigation[_Y], x1, y1, x2, y2)
            heading_error = (navigation[_PSI] - psi_line + math.pi) % (2.0 * math.pi) - math.pi
            navigation += (cross_track, along_track, heading_error)  # the line guidance's signs
        else:
            navigation += (0.0, 0.0, 0.0)
        return np.array(navigation, dtype=np.float64)

    def _info(self, state) -> dict:
        t = state.t if self._end_time is None else self._end_time
        return {"t": t, "status": self._status, "message": self._message, "leg": self.sim.leg,
                "true_state": dict(zip(NAVIGATION_NAMES, state[TRUE_STATE]))}

    def _checked_action(self, action) -> tuple[np.ndarray, list[float]]:
        """The action as an array and as a list of floats, once it is 4 numbers inside the Box."""
        try:
            values = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an int past a float's range
            values = None
        if values is None or values.shape != (4,):
            names = ACTION_NAMES[self.action_kind]
            raise InputError([f"action = {describe_value(action)}: must be 4 numbers ({', '.join(names)})"],
                             source="MaresEnv.step")
        listed, low, high = values.tolist(), self._low_list, self._high_list
        u, r, w, q = listed  # this runs every step: four comparisons written out, no generator
        if not (low[0] <= u <= high[0] and low[1] <= r <= high[1] and low[2] <= w <= high[2]
                and low[3] <= q <= high[3]):  # NaN fails too
            names, units = ACTION_NAMES[self.action_kind], ACTION_UNITS[self.action_kind]
            problems = [f"action[{i}] ({names[i]}) = {listed[i]!r}: must be in [{low[i]:g}, {high[i]:g}] {units[i]} "
                        f"(the action space of action = {self.action_kind!r})"
                        for i in range(4) if not low[i] <= listed[i] <= high[i]]
            raise InputError(problems, source="MaresEnv.step")
        return values, listed

    def _reward(self, observation: np.ndarray, action: np.ndarray, listed: list[float], info: dict) -> float:
        if self.reward_fn is None:
            cross_track = float(observation[CROSS_TRACK]) if self.line is not None else None
            return default_reward(cross_track, listed, self._high_list, self.effort_weight)
        value = self.reward_fn(observation, action, info)
        if not _is_finite_number(value):
            raise InputError([f"reward(obs, action, info) = {describe_value(value)}: must return a finite number"],
                             source="MaresEnv.step")
        return float(value)


def default_reward(cross_track: float | None, action: Sequence[float], high: Sequence[float],
                   effort_weight: float) -> float:
    """-(|cross_track| + effort_weight * sum((action / high)^2)); no cross-track term without a line (None)."""
    (a0, a1, a2, a3), (h0, h1, h2, h3) = action, high  # this runs every step: no generator
    effort = (a0 / h0) ** 2 + (a1 / h1) ** 2 + (a2 / h2) ** 2 + (a3 / h3) ** 2  # summed in the order sum() did
    return -((abs(cross_track) if cross_track is not None else 0.0) + effort_weight * effort)


def _picture(track: np.ndarray, line) -> np.ndarray:
    """An RGB image (RENDER_SIZE) of a (t, x, y, z) track: the plan view, north up, and the depth over time."""
    from matplotlib.figure import Figure  # only when rendering: importing matplotlib costs a second
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    height, width = RENDER_SIZE
    figure = Figure(figsize=(width / 100.0, height / 100.0), dpi=100)
    canvas = FigureCanvasAgg(figure)
    plan, depth = figure.subplots(1, 2)
    if line is not None:
        x1, y1, x2, y2 = line
        plan.plot([y1, y2], [x1, x2], linestyle="--", color="grey", linewidth=1.0, label="line")
    t, north, east, down = track.T  # as _record appends them: t, x, y, z
    plan.plot(east, north, color="tab:blue", linewidth=1.2, label="true path")
    plan.plot(east[-1:], north[-1:], "o", color="tab:blue")
    plan.set_xlabel("east y (m)")
    plan.set_ylabel("north x (m)")
    plan.set_aspect("equal", adjustable="datalim")
    plan.set_title("plan view")
    depth.plot(t, down, color="tab:blue", linewidth=1.2)
    depth.invert_yaxis()
    depth.set_xlabel("t (s)")
    depth.set_ylabel("depth z (m)")
    depth.set_title("depth")
    figure.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def _action_high(loaded: LoadedMission, action: str) -> np.ndarray:
    """The upper bounds of the action (the lower ones are their negatives): the bounds of a command of the link
    (maresim.link.commands.CommandBounds, from the nominal vehicle)."""
    bounds = CommandBounds.of(loaded)
    return np.array(bounds.references if action == "references" else bounds.thrust, dtype=np.float64)


def _check_external_parts(loaded: LoadedMission, action: str, source: str) -> None:
    """Refuse a mission the action cannot reach: no external part, or one with the other action's control."""
    control = ACTION_CONTROLS[action]
    problems, external = [], 0
    for index, leg in enumerate(loaded.mission.legs):
        for part_name in ("horizontal", "vertical"):
            part = getattr(leg, part_name)
            if part is None or part.mode != "external":
                continue
            external += 1
            if part.control != control:
                problems.append(f"legs[{index}].{part_name}.control = {part.control!r}: action = {action!r} needs "
                                f"control = {control!r} on every external part (this part would ignore the action); "
                                f"change the control or use action = "
                                f"{next(k for k, v in ACTION_CONTROLS.items() if v == part.control)!r}")
    if not external:
        thrust = ', control = "thrust"' if action == "thrust" else ""
        problems.append(f"legs: no leg has an external part, so action = {action!r} would reach nothing; give at "
                        f"least one leg horizontal = {{ mode = \"external\"{thrust} }} and/or vertical = "
                        f"{{ mode = \"external\"{thrust} }}")
    if problems:
        raise InputError(problems, source=f"MaresEnv: {source}")


def _checked_line(line) -> tuple[float, float, float, float]:
    """``[[x1, y1], [x2, y2]]`` (m) as (x1, y1, x2, y2), two distinct finite points."""
    try:
        points = np.asarray(line, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int past a float's range
        points = None
    if points is None or points.shape != (2, 2) or not np.all(np.isfinite(points)):
        raise InputError([f"line = {describe_value(line)}: must be [[x1, y1], [x2, y2]], two points of finite "
                          f"numbers (m, north and east)"], source="MaresEnv")
    length = math.hypot(*(points[1] - points[0]))
    if length < LINE_LENGTH:
        raise InputError([f"line = {describe_value(line)}: its points are {length:g} m apart; they must be at "
                          f"least {LINE_LENGTH:g} m apart (a line needs a direction)"], source="MaresEnv")
    return tuple(float(value) for value in points.ravel())


def _whole_number(name: str, value, minimum: int, source: str = "MaresEnv") -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError([f"{name} = {describe_value(value)}: must be a whole number >= {minimum}"], source=source)
    return int(value)


def _is_finite_number(value) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating)) \
        and abs(value) <= sys.float_info.max  # NaN, inf and an int past a float's range fail


def _finite_number(name: str, value, minimum: float) -> float:
    if not _is_finite_number(value) or value < minimum:
        raise InputError([f"{name} = {describe_value(value)}: must be a finite number >= {minimum:g}"],
                         source="MaresEnv")
    return float(value)


__all__ = ["MaresEnv", "open_water", "default_reward", "OBSERVATION", "OBSERVATION_NAMES", "OBSERVATION_INDEX",
           "NAVIGATION_NAMES", "PATH_NAMES", "ACTION_NAMES", "OBSERVATION_UNITS", "RENDER_MODES", "RENDER_SIZE"]
