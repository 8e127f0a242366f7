"""Absurd values given to the public API (maresim.fly, load_mission, Simulation, FlightResult, maresim.linear,
the gym env) are refused with an InputError naming the value, never an OverflowError, a TypeError, an
AttributeError or one of Arrow's or gymnasium's errors from deep inside.

Each case below leaked one of those before (found by calling the API with huge ints, None, wrong types, NaN and
inf); the expected text is the name the refusal must give, so that the user knows which argument to fix.
"""

from __future__ import annotations

import pytest

import maresim
from maresim import linear
from maresim.envs.mares_env import MaresEnv, open_water
from maresim.errors import InputError

#: An int no float can hold (math.isfinite, float() and numpy raise OverflowError on it).
HUGE = 10**400


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    """A short external-leg mission (two seconds), flown in memory and streamed into a folder."""
    mission = open_water("references", max_time=2.0)
    loaded = maresim.load_mission(mission)
    folder = tmp_path_factory.mktemp("hostile") / "run"
    return {"mission": mission, "thrust_mission": open_water("thrust", max_time=2.0), "loaded": loaded,
            "flown": maresim.fly(loaded), "stored": maresim.run(loaded, folder, plots=False),
            "vehicle": loaded.vehicle, "trim": linear.trim(loaded.vehicle)}


def _with(mission: dict, **values) -> dict:
    return {**mission, **values}


def _stepped(env_kwargs: dict, action, api) -> None:
    env = MaresEnv(api["mission"], **env_kwargs)
    env.reset(seed=0)
    env.step(action)


#: (id, call(api), a text the refusal must hold). Before the fix: the exception each leaked.
CASES = [
    # OverflowError: int too large to convert to float
    ("gains_huge_int", lambda a: maresim.fly(a["loaded"], gains={"line": {"K_pd": HUGE}}), "gains.line.K_pd"),
    ("max_time_huge_int", lambda a: maresim.load_mission(_with(a["mission"], max_time=HUGE)), "max_time"),
    # OSError: [Errno 36] File name too long
    ("mission_name_too_long", lambda a: maresim.load_mission("a" * 5000), "cannot be looked up: File name too long"),
    # OverflowError: int too big to convert / TypeError / ValueError from numba's argument conversion
    ("step_huge_negative", lambda a: maresim.Simulation(a["mission"]).step(-1), "ticks = -1"),
    ("step_none", lambda a: maresim.Simulation(a["mission"]).step(None), "ticks = None"),
    ("step_text", lambda a: maresim.Simulation(a["mission"]).step("x"), "ticks = 'x'"),
    ("step_nan", lambda a: maresim.Simulation(a["mission"]).step(float("nan")), "ticks = nan"),
    ("step_fraction", lambda a: maresim.Simulation(a["mission"]).step(1.5), "ticks = 1.5"),
    # OverflowError (math.isfinite, numpy's float conversion)
    ("set_references_huge_int", lambda a: maresim.Simulation(a["mission"]).set_references(u=HUGE), "u = 1000"),
    ("set_thrust_huge_int", lambda a: maresim.Simulation(a["thrust_mission"]).set_thrust([HUGE] * 4), "thrusts ="),
    # TypeError (not iterable), UFuncTypeError, ArrowNotImplementedError, ArrowInvalid, OverflowError
    ("read_log_columns_int", lambda a: a["flown"].read_log(5), "columns = 5"),
    ("read_log_columns_text", lambda a: a["flown"].read_log("psi"), "columns = 'psi'"),
    ("read_log_legs_int", lambda a: a["flown"].read_log(legs=5), "legs = 5"),
    ("read_log_start_text", lambda a: a["flown"].read_log(start="a"), "start = 'a'"),
    ("read_log_start_huge_int", lambda a: a["flown"].read_log(start=HUGE), "start = 1000"),
    ("read_log_start_nan", lambda a: a["flown"].read_log(start=float("nan")), "start = nan"),
    ("read_log_end_list", lambda a: a["flown"].read_log(end=[1]), "end = [1]"),
    ("stored_read_log_start_text", lambda a: a["stored"].read_log(start="a"), "start = 'a'"),
    ("stored_read_log_start_huge_int", lambda a: a["stored"].read_log(start=HUGE), "start = 1000"),
    ("stored_read_log_start_complex", lambda a: a["stored"].read_log(start=1 + 2j), "start = (1+2j)"),
    ("log_chunks_columns_int", lambda a: list(a["stored"].log_chunks(5)), "columns = 5"),
    # TypeError: expected str, bytes or os.PathLike object
    ("save_none", lambda a: a["flown"].save(None), "folder = None"),
    ("run_out_int", lambda a: maresim.run(a["loaded"], 5, plots=False), "out = 5"),
    # OverflowError, TypeError, ValueError from float(); AttributeError of a None vehicle or trim
    ("trim_u_huge_int", lambda a: linear.trim(a["vehicle"], u=HUGE), "u = 1000"),
    ("trim_u_none", lambda a: linear.trim(a["vehicle"], u=None), "u = None"),
    ("trim_depth_text", lambda a: linear.trim(a["vehicle"], depth="a"), "depth = 'a'"),
    ("trim_heading_list", lambda a: linear.trim(a["vehicle"], heading=[1]), "heading = [1]"),
    ("trim_current_huge_int", lambda a: linear.trim(a["vehicle"], current=[HUGE] * 3), "current = "),
    ("trim_vehicle_none", lambda a: linear.trim(None), "vehicle = None"),
    ("linearize_trim_none", lambda a: linear.linearize(a["vehicle"], None), "trim = None"),
    ("linearize_vehicle_none", lambda a: linear.linearize(None, a["trim"]), "vehicle = None"),
    ("linearize_step_none", lambda a: linear.linearize(a["vehicle"], a["trim"], step=None), "step = None"),
    ("linearize_step_huge_int", lambda a: linear.linearize(a["vehicle"], a["trim"], step=HUGE), "step = 1000"),
    ("linearize_name_int", lambda a: linear.linearize(a["vehicle"], a["trim"], name=5), "name = 5"),
    ("plant_system_vehicle_none", lambda a: linear.plant_system(None), "vehicle = None"),
    ("plant_system_current_huge_int", lambda a: linear.plant_system(a["vehicle"], [HUGE] * 3), "current = "),
    # OverflowError; TypeError: unhashable type: 'list'; gymnasium.error.Error
    ("env_effort_weight_huge_int", lambda a: MaresEnv(a["mission"], effort_weight=HUGE), "effort_weight = 1000"),
    ("env_line_huge_int", lambda a: MaresEnv(a["mission"], line=[[HUGE, 0], [0, 0]]), "line = "),
    ("env_action_list", lambda a: MaresEnv(a["mission"], action=["thrust"]), "action = ['thrust']"),
    ("env_reset_seed_negative", lambda a: MaresEnv(a["mission"]).reset(seed=-1), "seed = -1"),
    ("env_reset_seed_text", lambda a: MaresEnv(a["mission"]).reset(seed="a"), "seed = 'a'"),
    ("env_reset_seed_fraction", lambda a: MaresEnv(a["mission"]).reset(seed=1.5), "seed = 1.5"),
    ("env_step_huge_int", lambda a: _stepped({}, [HUGE] * 4, a), "action = "),
    ("env_reward_huge_int", lambda a: _stepped({"reward": lambda o, x, i: HUGE}, [0.0] * 4, a), "reward(obs"),
]


@pytest.mark.parametrize("call, expected", [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_an_absurd_value_is_refused_with_an_input_error_naming_it(api, call, expected):
    """Each call leaked a raw OverflowError, TypeError, ValueError, AttributeError, OSError or an Arrow or
    gymnasium error. Planted (one at a time, each seen to fail its cases): _finite without its range test
    (set_references_huge_int: OverflowError), linear._number skipped in trim (trim_u_none: TypeError),
    api._checked_time dropped (the seven read_log start/end cases: UFuncTypeError, Arrow errors),
    resolve_mission's OSError guard removed (mission_name_too_long: OSError), Simulation.step's ticks check
    removed (step_*: OverflowError, TypeError, ValueError)."""
    with pytest.raises(InputError) as caught:
        call(api)
    assert expected in str(caught.value)


def test_a_huge_step_flies_the_rest_of_the_run_and_a_huge_frame_skip_ends_the_episode(api):
    """``step(ticks)`` with more ticks than the mission has flies it to its end (as its docstring says: fewer
    if the run ends), as does an env whose frame_skip is beyond any mission: both raised OverflowError.
    The end is the mission's max_time (2 s), from the mission dict, not from the code. Planted: the ticks
    clamped to self.ticks - 1 (the run stops a tick short: not done)."""
    simulation = maresim.Simulation(api["mission"])
    simulation.step(10**30)
    assert simulation.done
    result = simulation.result()
    assert result.status == "time_limit"
    assert result.log["t"].iloc[-1] == pytest.approx(api["mission"]["max_time"])
    env = MaresEnv(api["mission"], frame_skip=2**70)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step([0.0] * 4)
    assert truncated and not terminated and info["t"] == pytest.approx(api["mission"]["max_time"])


def test_an_absurd_value_keeps_the_simulation_usable(api):
    """A refused step or reference changes nothing: the run then flies as one never refused (the same log as
    fly's, bit for bit). Planted: the ticks check after the compiled call (a NaN step flew)."""
    simulation = maresim.Simulation(api["mission"])
    for bad in (None, -3, 2.5, float("nan")):
        with pytest.raises(InputError):
            simulation.step(bad)
    with pytest.raises(InputError):
        simulation.set_references(u=HUGE)
    simulation.run()
    assert simulation.result().log.equals(api["flown"].log)
