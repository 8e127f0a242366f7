"""The gymnasium adapter maresim.envs (docs/envs.md): registration, spaces read from the vehicle file, the
observation against a Simulation driven by hand and against the true state, seeded determinism, the end of an
episode, the reward, errors, gymnasium's checker, the PD example and the benchmark."""

from __future__ import annotations

import math
import re
import runpy
import tomllib
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import maresim  # noqa: E402
import maresim.envs  # noqa: E402
from maresim.envs.bench import env_steps_per_second  # noqa: E402
from maresim.errors import InputError, MaresimError  # noqa: E402

ROOT = Path(__file__).parents[1]
DATA = ROOT / "src" / "maresim" / "model" / "data"
MARES = tomllib.loads((DATA / "mares.toml").read_text())
CONTROL_PERIOD = tomllib.loads((DATA / "mares.gains.toml").read_text())["loop"]["control_period"]
TRUTH = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def mission(horizontal=None, vertical=None, *, max_time=30.0, **sections) -> dict:
    """MARES at rest at 5 m heading north, one leg (both parts external with velocity control by default)."""
    return {"name": "env-test", "seed": 0, "max_time": max_time,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
            "legs": [{"name": "agent", "horizontal": horizontal or {"mode": "external"},
                      "vertical": vertical or {"mode": "external"}}], **sections}


THRUST_PARTS = {"horizontal": {"mode": "external", "control": "thrust"},
                "vertical": {"mode": "external", "control": "thrust"}}
POSITIONING = {"positioning": {"rate_hz": 0.5, "sigma": 1.5}}


def make(**options):
    return gymnasium.make("maresim/Mares-v0", **options)


def actions(kind: str, count: int, seed: int = 7) -> np.ndarray:
    """A fixed, varied action sequence inside the Box (drawn once, independent of the env)."""
    rng = np.random.default_rng(seed)
    if kind == "references":
        high = np.array([MARES["limits"]["top_speed"], 1.0, MARES["limits"]["top_speed"], 1.0])
        return rng.uniform(-0.5, 0.5, (count, 4)) * high
    forces = {t["name"]: t["max_force"] for t in MARES["thrusters"]}
    return rng.uniform(-0.5, 0.5, (count, 4)) * np.array([forces[n] for n in ("port", "starboard", "fore", "aft")])


# --- registration and spaces ---------------------------------------------------------------------------------


def test_the_env_is_registered_on_import_and_by_module_path():
    """gymnasium.make finds maresim/Mares-v0 once maresim.envs is imported, and by "maresim.envs:" without it.

    Catches a registration under another id or an entry point that does not import."""
    assert "maresim/Mares-v0" in gymnasium.registry
    env = gymnasium.make("maresim.envs:maresim/Mares-v0")
    assert isinstance(env.unwrapped, maresim.envs.MaresEnv)


def test_the_action_boxes_are_the_vehicle_file_limits(tmp_path):
    """references: +-top speed for u and w, +-1 rad/s (the mission format's rate range) for r and q; thrust:
    each thruster's max_force, in the order port, starboard, fore, aft, from a vehicle file whose thrusters are
    listed in another order and have four different limits.

    Catches hard-coded limits (MARES's 1.46 m/s or 21.5 N) and thrusters taken in the file's order."""
    references = make(action="references").action_space
    top = MARES["limits"]["top_speed"]
    assert references.low.tolist() == [-top, -1.0, -top, -1.0] and references.high.tolist() == [top, 1.0, top, 1.0]

    text = (DATA / "mares.toml").read_text()
    head, *blocks = text.split("[[thrusters]]")
    last, limits = blocks[-1].split("[limits]")
    blocks[-1] = last
    forces = {"port": 11.0, "starboard": 12.0, "fore": 13.0, "aft": 14.0}
    rewritten = []
    for block in reversed(blocks):  # aft, fore, starboard, port
        name = re.search(r'name = "(\w+)"', block).group(1)
        rewritten.append(re.sub(r"max_force = [0-9.]+", f"max_force = {forces[name]}", block))
    (tmp_path / "odd.toml").write_text(head + "".join("[[thrusters]]" + b for b in rewritten) + "[limits]" + limits)
    (tmp_path / "odd.gains.toml").write_text((DATA / "mares.gains.toml").read_text())
    thrust = make(action="thrust", mission={**mission(**THRUST_PARTS), "vehicle": str(tmp_path / "odd.toml")})
    assert thrust.action_space.high.tolist() == [11.0, 12.0, 13.0, 14.0]
    assert thrust.action_space.low.tolist() == [-11.0, -12.0, -13.0, -14.0]


# --- the observation -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["references", "thrust"])
def test_the_observation_is_what_a_simulation_driven_by_hand_gives(kind):
    """The env and a maresim.Simulation of the same mission and seed, given the same actions by hand
    (set_references(u, r, w, q) / set_thrust), agree exactly at every step: x, y are the estimate (x_est, y_est,
    which differ from the true x, y), then z, the attitude, the body velocities the controllers read and the rates,
    then the line errors of the estimated position (the line's geometry written here); info's true state is the
    truth.

    Planted and caught: the observation reading the true x, y instead of x_est, y_est; the line errors measured
    from the true x, y (the observation's x, y right, its cross-track the truth's); the references passed as
    (r, u, ...) (u and r swapped); the thrusts passed in another order."""
    data = mission(**(THRUST_PARTS if kind == "thrust" else {}), **POSITIONING)
    a, b = np.array([0.0, 0.0]), np.array([30.0, 40.0])  # psi_line = atan2(40, 30)
    direction = (b - a) / np.linalg.norm(b - a)
    env = make(mission=data, action=kind, line=[a.tolist(), b.tolist()])
    observation, _ = env.reset(seed=5)
    sim = maresim.Simulation(data, seed=5)
    apart = cross_apart = 0.0
    for action in actions(kind, 300):
        if kind == "references":
            sim.set_references(u=action[0], r=action[1], w=action[2], q=action[3])
        else:
            sim.set_thrust(action)
        sim.step()
        observation, _, _, _, info = env.step(action)
        s = sim.state
        assert observation[:12].tolist() == list(s.measured)  # what the controllers read (observe="measured")
        assert s.measured[:2] == (s.x_est, s.y_est)  # exact instruments: the rest but u, v, w (the model's) true
        assert s.measured[2:6] + s.measured[9:] == (s.z, s.phi, s.theta, s.psi, s.p, s.q, s.r)
        assert info["true_state"] == {name: getattr(s, name) for name in TRUTH} and info["t"] == s.t
        offset = np.array([s.x_est, s.y_est]) - a
        cross = direction[0] * offset[1] - direction[1] * offset[0]
        assert observation[12] == pytest.approx(cross, abs=1e-9)
        assert observation[13] == pytest.approx(float(offset @ direction), abs=1e-9)
        apart = max(apart, math.hypot(s.x_est - s.x, s.y_est - s.y))
        true_cross = direction[0] * (s.y - a[1]) - direction[1] * (s.x - a[0])
        cross_apart = max(cross_apart, abs(cross - true_cross))
    # the estimate is not the truth, so reading the truth would fail above (measured, seed 5: 3.19 m apart at
    # most, their cross-tracks 1.02 m)
    assert apart > 1.0 and cross_apart > 0.3


#: Noise and bias on every instrument of [sensors] (each value its own, so that a component read from another fails).
NOISY_SENSORS = {"sensors": {"depth": {"sigma": 0.05, "bias": 0.2}, "attitude": {"sigma_deg": 1.0, "bias_deg": 0.5},
                             "rates": {"sigma_deg_s": 0.5, "bias_deg_s": -0.2}}}


@pytest.mark.parametrize("observe", ["measured", "true"])
def test_the_observation_is_what_the_controllers_read_or_the_truth_when_asked(observe):
    """With noisy [sensors], observe="measured" (the default) gives at every step the x_meas ... r_meas the log
    holds for the tick observed (the episode's log, read after it: the loop's own record of what its controllers
    read), which is never the truth in depth; observe="true" gives the true x ... r of the log's row and of info.

    Planted and caught: the env observing the true state (sim.state[1:13]) with observe="measured", and the
    measured one with observe="true"; the snapshot measured at the tick before (its noise one row off)."""
    env = make(mission=mission(max_time=2.0, **NOISY_SENSORS), **({} if observe == "measured" else {"observe": "true"}))
    observation, info = env.reset(seed=4)
    seen = [(info["t"], observation[:12].tolist(), info["true_state"])]
    for action in actions("references", 400):
        observation, _, terminated, truncated, info = env.step(action)
        seen.append((info["t"], observation[:12].tolist(), info["true_state"]))
        if terminated or truncated:
            break
    log = env.unwrapped.sim.result().log
    assert len(seen) == len(log) + 1  # every tick observed, the last one twice (the tick that ends the run)
    columns = [f"{name}_meas" for name in TRUTH] if observe == "measured" else list(TRUTH)
    for t, observed, truth in seen:
        row = log.iloc[round(t / CONTROL_PERIOD)]
        assert row["t"] == pytest.approx(t, abs=1e-9)
        assert observed == [row[name] for name in columns]
        if observe == "measured":
            assert observed[2] != truth["z"] and observed[2] == row["z_meas"] != row["z"]
        else:
            assert observed == [truth[name] for name in TRUTH]


def test_an_unknown_observe_is_refused():
    """observe must be "measured" or "true"; anything else is an InputError naming the value (not a silent
    fallback to one of them)."""
    with pytest.raises(InputError, match="observe = 'noisy': must be 'measured'"):
        make(observe="noisy")


def test_without_positioning_the_observation_is_the_true_state_and_the_line_errors_its_geometry():
    """No [positioning]: x, y are the true ones; with a line, cross-track, along-track and heading error are
    those of the true pose from the line's geometry written here (cross-track positive to the right).

    Planted and caught: the cross-track sign flipped, the along-track measured from the end point, the heading
    error not wrapped."""
    a = np.array([10.0, -5.0])
    b = a + 60.0 * np.array([math.cos(math.radians(-170.0)), math.sin(math.radians(-170.0))])  # yaw -170 deg
    env = make(mission=mission(), line=[a.tolist(), b.tolist()])
    env.reset(seed=1)
    direction = (b - a) / np.linalg.norm(b - a)
    psi_line = math.atan2(direction[1], direction[0])
    farthest = 0.0
    for action in actions("references", 400, seed=3) + np.array([0.8, 0.3, 0.0, 0.0]):
        observation, _, _, _, info = env.step(np.clip(action, env.action_space.low, env.action_space.high))
        truth = info["true_state"]
        offset = np.array([truth["x"], truth["y"]]) - a
        right = direction[0] * offset[1] - direction[1] * offset[0]  # NED: +90 deg from the line's direction
        error = math.remainder(truth["psi"] - psi_line, 2 * math.pi)
        assert observation[:2].tolist() == [truth["x"], truth["y"]]
        assert observation[12] == pytest.approx(right, abs=1e-9)
        assert observation[13] == pytest.approx(float(offset @ direction), abs=1e-9)
        assert observation[14] == pytest.approx(error, abs=1e-9) and -math.pi <= observation[14] < math.pi
        farthest = max(farthest, abs(right))
    assert farthest > 5.0  # starts 6.7 m left of it: the sign is tested on a sizeable offset
    assert observation[5] - math.radians(-170.0) > math.pi  # the yaw turned far enough for the error to wrap


@pytest.mark.parametrize("line", [None, [[0.0, 10.0], [100.0, 10.0]]])
def test_the_observation_has_one_layout_and_a_box_bounded_where_the_physics_bounds_it(line):
    """With or without a line the observation has the 15 components of the docs' table, in that order (names from
    docs/envs.md's table, not from the module); without a line the path errors are 0. The Box is [-pi/2, pi/2]
    on the pitch and [-pi, pi] on the heading error, unbounded elsewhere, and every observation of an episode
    pitching nose up at 0.3 rad/s until the simulation stops it lies inside it.

    Planted and caught: the Box built with 12 components without a line (the old layout); the pitch bound
    written as +-pi/4."""
    table = (ROOT / "docs" / "envs.md").read_text().split("## Observation")[1].split("## Rendering")[0]
    documented = []
    for row in re.findall(r"^\| ([0-9, ]+) \| (.+?) \|", table, re.M):
        documented.extend(name.strip(" `") for name in row[1].split(","))
    env = make(mission=mission(max_time=20.0), line=line)
    space = env.observation_space
    assert env.unwrapped.observation_names == tuple(documented) and space.shape == (15,)
    bounded = {"theta": math.pi / 2, "heading_error": math.pi}
    for index, name in enumerate(documented):
        limit = bounded.get(name, math.inf)
        assert (space.low[index], space.high[index]) == (-limit, limit), name
    observation, _ = env.reset(seed=0)
    highest = -math.inf
    while True:
        assert observation.shape == (15,) and space.contains(observation)
        if line is None:
            assert observation[12:].tolist() == [0.0, 0.0, 0.0]
        highest = max(highest, observation[4])
        observation, _, terminated, truncated, info = env.step(np.array([0.5, 0.0, 0.0, 0.3]))
        if terminated or truncated:
            break
    assert info["status"] == "failed" and highest > math.radians(85.0)  # up to the pitch limit


def test_render_rgb_array_draws_the_plan_and_depth_of_the_true_track():
    """render_mode="rgb_array": render() is a uint8 image of RENDER_SIZE x 3, not blank, and it changes as the
    vehicle moves (after 300 steps of a turn it differs from the first frame); without a render mode it is None;
    another mode is an InputError.

    Planted and caught: the track not recorded on step (the frame after 300 steps equals the first)."""
    env = make(mission=mission(), render_mode="rgb_array", line=[[0.0, 10.0], [100.0, 10.0]])
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (480, 960, 3)
    assert first.min() < 100 and first.max() == 255  # lines on a white background
    for _ in range(300):
        env.step(np.array([1.0, 0.3, 0.2, 0.0]))
    later = env.render()
    assert later.shape == first.shape and np.mean(np.any(later != first, axis=2)) > 0.01
    plain = make(mission=mission())
    plain.reset(seed=0)
    assert plain.render() is None
    with pytest.raises(InputError, match="render_mode = 'human': must be None or 'rgb_array'"):
        maresim.envs.MaresEnv(render_mode="human")  # gymnasium.make would wrap it in its HumanRendering


def test_render_fps_is_the_rate_of_env_steps_in_mission_time():
    """metadata["render_fps"] is 1 / (frame_skip x the control period): the shipped gains' 0.01 s makes 100 steps
    a second at frame_skip 1 and 20 at frame_skip 5 (gymnasium's checker warned that none was declared).
    Planted and caught: the frame_skip left out (100 at frame_skip 5)."""
    assert CONTROL_PERIOD == 0.01
    for skip, fps in ((1, 100.0), (5, 20.0)):
        env = maresim.envs.MaresEnv(mission(), frame_skip=skip, render_mode="rgb_array")
        assert env.metadata["render_fps"] == pytest.approx(fps, rel=1e-12)
    assert "render_fps" not in maresim.envs.MaresEnv.metadata  # the class's own is not changed per instance


# --- seeds -----------------------------------------------------------------------------------------------------


def test_the_same_seed_gives_the_same_trajectory_bit_for_bit_and_another_seed_another():
    """Two envs reset with the same seed and given the same actions observe exactly the same (==); a third with
    another seed observes other estimates (the fixes' noise is the seed's).

    Planted and caught: reset ignoring its seed (flying the mission's own seed)."""
    data = mission(**POSITIONING)
    first, second, other = (make(mission=data) for _ in range(3))
    trajectories = []
    for env, seed in ((first, 11), (second, 11), (other, 12)):
        observation, _ = env.reset(seed=seed)
        rows = [observation]
        for action in actions("references", 500):
            rows.append(env.step(action)[0])
        trajectories.append(np.array(rows))
    assert np.array_equal(trajectories[0], trajectories[1])
    assert not np.array_equal(trajectories[0][:, :2], trajectories[2][:, :2])


@pytest.mark.parametrize("kind", ["references", "thrust"])
def test_gymnasiums_checker_passes(kind):
    """gymnasium.utils.env_checker.check_env on the unwrapped env (spaces, reset/step signatures, seeding)."""
    from gymnasium.utils.env_checker import check_env

    env = make(action=kind, line=[[0.0, 10.0], [100.0, 10.0]])
    check_env(env.unwrapped)


# --- the end of an episode -------------------------------------------------------------------------------------


def run_out(env, action, limit: int = 100_000):
    """Step with a fixed action until the episode ends; (steps, last step's returns)."""
    for count in range(1, limit + 1):
        returned = env.step(action)
        if returned[2] or returned[3]:
            return count, returned
    raise AssertionError("the episode did not end")


def last_row(env) -> dict:
    """The true state of the flight's last logged row (the result's log, not the env)."""
    row = env.unwrapped.sim.result().log.iloc[-1]
    return {name: row[name] for name in TRUTH}


def test_max_time_truncates_and_finished_legs_terminate():
    """max_time (mission) ends the episode truncated at t = max_time with status time_limit; a mission whose one leg
    ends after 2 s terminates at 2 s (completed); both report the time and the true state of the flight's last
    logged row. frame_skip = 10 takes 10 control periods (of the gains file) a step.

    Planted and caught: terminated and truncated swapped, frame_skip ignored (10 times the steps)."""
    env = make(mission=mission(max_time=3.0), frame_skip=10)
    env.reset(seed=0)
    steps, (_, _, terminated, truncated, info) = run_out(env, np.zeros(4))
    assert (terminated, truncated, info["status"]) == (False, True, "time_limit")
    assert info["t"] == 3.0 and info["true_state"] == last_row(env)
    assert steps == round(3.0 / (10 * CONTROL_PERIOD)) + 1  # and one tick that ends the run without moving
    timed = mission(max_time=30.0)
    timed["legs"][0]["until"] = {"time": 2.0}
    env = make(mission=timed)
    env.reset(seed=0)
    steps, (_, _, terminated, truncated, info) = run_out(env, np.zeros(4))
    assert (terminated, truncated, info["status"]) == (True, False, "completed")
    assert info["t"] == pytest.approx(2.0, abs=1e-9) and info["true_state"] == last_row(env)
    with pytest.raises(MaresimError, match="the episode has ended \\(completed\\); call reset"):
        env.step(np.zeros(4))


def test_a_supervisor_abort_terminates():
    """Full thrust down on the vertical pair passes safety.max_depth = 8 m: terminated, status aborted, with the
    supervisor's message, and the true depth then beyond 8 m.

    Catches an abort reported as truncated or not at all (the episode would run to max_time)."""
    env = make(mission=mission(**THRUST_PARTS, max_time=120.0, safety={"max_depth": 8.0}), action="thrust")
    env.reset(seed=0)
    high = env.action_space.high
    deepest = 0.0
    for _ in range(100_000):
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0, high[2], high[3]]))
        deepest = max(deepest, info["true_state"]["z"])
        if terminated or truncated:
            break
    assert (terminated, truncated, info["status"]) == (True, False, "aborted")
    assert "supervisor" in info["message"] and deepest > 8.0 and info["t"] < 120.0


# --- the reward ------------------------------------------------------------------------------------------------


def test_the_default_reward_is_path_error_and_effort_and_a_callable_replaces_it():
    """Default: -(|cross-track| + 0.1 sum((a / high)^2)), the cross-track from the true position (no positioning)
    and the line y = 10 m written here, the bounds from the vehicle file. reward=fn gets (obs, action, info).

    Planted and caught: the cross-track without abs, the effort not normalised by the bounds."""
    top = MARES["limits"]["top_speed"]
    high = np.array([top, 1.0, top, 1.0])
    env = make(mission=mission(), line=[[0.0, 10.0], [100.0, 10.0]])
    env.reset(seed=0)
    for action in actions("references", 50):
        _, reward, _, _, info = env.step(action)
        distance = abs(info["true_state"]["y"] - 10.0)
        assert reward == pytest.approx(-(distance + 0.1 * np.sum((action / high) ** 2)), rel=1e-12)
    seen = []
    env = make(mission=mission(), reward=lambda obs, action, info: seen.append((obs, action, info)) or info["t"])
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.5, 0.0, 0.0, 0.0]))
    assert reward == pytest.approx(CONTROL_PERIOD) and seen[0][1].tolist() == [0.5, 0.0, 0.0, 0.0]
    bad = make(mission=mission(), reward=lambda obs, action, info: float("nan"))
    bad.reset(seed=0)
    with pytest.raises(InputError, match="reward\\(obs, action, info\\) = nan: must return a finite number"):
        bad.step(np.zeros(4))


# --- bad input -----------------------------------------------------------------------------------------------


def test_bad_input_is_refused_with_what_where_the_value_and_the_range():
    """An action outside the Box (r = 1.5 rad/s, NaN), of the wrong length, an unknown action kind, a line of one
    point, frame_skip = 0: each an InputError naming the component, the value and the allowed range (the bounds
    from the vehicle file's top speed and the mission format's +-1 rad/s).

    Planted and caught: the action's bounds check skipped (the step would fly r = 1.5)."""
    env = make(mission=mission())
    env.reset(seed=0)
    with pytest.raises(InputError, match=re.escape("action[1] (r_ref) = 1.5: must be in [-1, 1] rad/s")):
        env.step(np.array([0.5, 1.5, 0.0, 0.0]))
    top = MARES["limits"]["top_speed"]
    with pytest.raises(InputError, match=re.escape(f"action[0] (u_ref) = nan: must be in [{-top:g}, {top:g}] m/s")):
        env.step(np.array([float("nan"), 0.0, 0.0, 0.0]))
    with pytest.raises(InputError, match="action = \\[1.0, 2.0\\]: must be 4 numbers \\(u_ref, r_ref, w_ref, q_ref\\)"):
        env.step([1.0, 2.0])
    with pytest.raises(InputError, match="action = 'joystick': must be one of 'references'"):
        make(action="joystick")
    with pytest.raises(InputError, match="line = .*must be at least 0.1 m apart"):
        make(line=[[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(InputError, match="frame_skip = 0: must be a whole number >= 1"):
        make(frame_skip=0)


def test_a_mission_the_action_cannot_reach_is_refused():
    """No external part (the paper's line mission): refused naming the file and what is needed; an external part
    with thrust control under action = "references" (and the reverse): refused naming the part.

    Catches a mission accepted whose actions would reach nothing (an agent trained on no effect)."""
    line_file = ROOT / "missions" / "paper" / "line.toml"
    with pytest.raises(InputError, match=f"{re.escape(str(line_file))}: legs: no leg has an external part.*"
                                         f"horizontal = {{ mode = \"external\" }}"):
        make(mission=str(line_file))
    with pytest.raises(InputError, match="mission 'env-test': legs\\[0\\].horizontal.control = 'thrust': action = "
                                         "'references' needs control = 'velocity'"):
        make(mission=mission(horizontal={"mode": "external", "control": "thrust"}))
    with pytest.raises(InputError, match="legs\\[0\\].vertical.control = 'velocity': action = 'thrust'"):
        make(mission=mission(horizontal={"mode": "external", "control": "thrust"}), action="thrust")


# --- the example, the docs and the benchmark -----------------------------------------------------------------------


def test_the_pd_example_reaches_and_holds_a_line_on_acoustic_fixes():
    """docs/examples/pd_policy_env.py's PD policy on (cross-track, heading error), navigating on the estimate, flies
    onto a line written here (from (-10, 30) m towards (290, -270) m, 14.1 m from the start): after 100 s the TRUE
    distance from it (info's true state, this geometry) is within 0.9 m RMS and 2.1 m at worst (measured: 0.31 m RMS,
    0.72 m at worst, seed 1; 0.28-0.38 m and 0.53-0.84 m on seeds 1-3), and the vehicle has gone over 110 m along it
    (measured 321 m). The mission's depth leg holds the true depth within 0.04 m of 5 m all along (measured 0.0124
    m at most, seeds 1-3).

    Planted and caught: the cross-track sign flipped in the env (the policy steers away from the line)."""
    example = runpy.run_path(str(ROOT / "docs" / "examples" / "pd_policy_env.py"), run_name="pd_policy_env")
    a, b = np.array([-10.0, 30.0]), np.array([290.0, -270.0])
    direction = (b - a) / np.linalg.norm(b - a)
    trace = example["fly"](line=[a.tolist(), b.tolist()], seed=1)
    t = np.array([row["t"] for row in trace])
    offset = np.array([[row["x"], row["y"]] for row in trace]) - a
    distance = np.abs(direction[0] * offset[:, 1] - direction[1] * offset[:, 0])
    late = distance[t > 100.0]
    assert distance[0] == pytest.approx(20.0 / math.sqrt(2.0), abs=0.01)  # after the first step
    assert math.sqrt(np.mean(late ** 2)) < 0.9 and late.max() < 2.1
    assert offset[-1] @ direction > 110.0
    assert np.max(np.abs(np.array([row["z"] for row in trace]) - 5.0)) <= 0.04


def test_the_python_example_of_docs_envs_runs():
    """docs/envs.md's python block runs and its asserts hold (a renamed option or component there fails here)."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "envs.md").read_text(), re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/envs.md", "exec"), {})


#: The README's PD example holds 5 m within this over its 60 s, true depth (measured 0.015 m at most; about 3x).
README_DEPTH_MARGIN = 0.05


def test_the_readme_pd_example_holds_its_depth_and_its_line():
    """README.md's gymnasium block, run as written: over its 60 s the TRUE depth of the flight (the simulation's
    log, every tick) stays within README_DEPTH_MARGIN of 5 m (measured: 0.015 m at most, 0.0033 m RMS; the seed
    changes nothing without positioning) and it ends within
    0.01 m of the line y = 10 m.

    Planted and caught: the example without its depth and pitch terms (w = q = 0: 8.4 m after 60 s); the
    depth term's sign flipped."""
    readme = (ROOT / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "maresim/Mares-v0" in b)
    printed = []
    namespace = {"print": lambda *values: printed.append(values)}
    exec(compile(block, "README.md", "exec"), namespace)
    log = namespace["env"].unwrapped.sim.result().log
    assert log["t"].iloc[-1] == pytest.approx(60.0)
    assert np.max(np.abs(log["z"] - 5.0)) <= README_DEPTH_MARGIN
    status, t, off_line, depth = printed[-1]
    assert status == "time_limit" and t == 60.0 and off_line < 0.01


def test_the_benchmark_measures_and_prints_nothing(capsys):
    """env_steps_per_second returns a rate of a plausible size and the library prints nothing."""
    rate = env_steps_per_second(steps=2000)
    assert 100.0 < rate < 1e7
    assert capsys.readouterr() == ("", "")
