"""Trials worth flying (issue 21, section 4) and the synthetic trials the identification tests use
(tests/trial_factory.py): the written missions validate and fly and excite what they claim, measured on the
true state against the mission files' numbers; the factory's channels have the stated rates and noise, its
commands replayed open loop through the true plant reproduce the flown state, and a seed gives the same trials.
"""

from __future__ import annotations

import json
import math
import re
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

import maresim
import trial_factory
from maresim.cli import app
from maresim.errors import InputError
from maresim.mission.loading import load_mission
from maresim.model.vehicle_file import builtin_vehicles
from maresim.trials import design_trials
from trial_factory import (CHANNEL_SENSORS, COMMANDS, CONTROL_PERIOD, STATE, TRUE_SCALE, replay, synthetic_flights,
                           synthetic_trials, true_plant)

MARES = tomllib.loads(builtin_vehicles()["mares"].read_text(encoding="utf-8"))
TOP_SPEED = MARES["limits"]["top_speed"]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The MARES trials as `design_trials` writes them: {name: (the file's TOML, its text)}."""
    folder = tmp_path_factory.mktemp("trials")
    design_trials("mares", folder)
    return folder, {path.stem: (tomllib.loads(path.read_text(encoding="utf-8")), path.read_text(encoding="utf-8"))
                    for path in folder.glob("*.toml")}


@pytest.fixture(scope="module")
def flights():
    """The designed trials flown against the true plant (TRUE_SCALE), seed 0, by name."""
    return {flight.design.name: flight for flight in synthetic_flights()}


def leg_means(flight, column, last):
    """The true ``column``'s mean over the last ``last`` s of each leg of the flight."""
    truth = flight.truth
    means = []
    for index in range(len(flight.design.mission["legs"])):
        rows = truth[truth["leg"] == index]
        means.append(rows.loc[rows["t"] >= rows["t"].max() - last, column].mean())
    return np.array(means)


@pytest.mark.parametrize("vehicle", ["mares", "remus100"])
def test_every_written_mission_validates_flies_and_takes_what_it_says(tmp_path, vehicle):
    """Each file validates as `maresim validate` checks it, flies to the end of its legs on the nominal vehicle,
    and its header, design.json and README give the time its legs take (their until.time summed from the file).
    Planted: the heave at speed at 0.7 of the top speed for REMUS 100 (the Munk moment takes its pitch: the
    flight stops at 49 s); a leg's time written as `duration` (validation refuses the key); design.json's
    duration without the run-up leg."""
    designs = design_trials(vehicle, tmp_path)
    index = json.loads((tmp_path / "design.json").read_text(encoding="utf-8"))
    readme = (tmp_path / "README.md").read_text(encoding="utf-8")
    assert sorted(index["trials"]) == sorted(design.name for design in designs) == sorted(
        path.stem for path in tmp_path.glob("*.toml"))
    for design in designs:
        path = tmp_path / f"{design.name}.toml"
        text = path.read_text(encoding="utf-8")
        legs = tomllib.loads(text)["legs"]
        takes = sum(leg["until"]["time"] for leg in legs)
        assert f"# Takes {takes:.0f} s" in text and f"{takes:.0f} s |" in readme
        assert index["trials"][design.name]["duration_s"] == pytest.approx(takes)
        assert "# Identifies: " + ", ".join(index["trials"][design.name]["identifies"]) in text
        loaded = load_mission(path)
        flown = maresim.fly(loaded, gains={"loop": {"control_period": CONTROL_PERIOD}})
        assert flown.status == "completed", (design.name, flown.message)
        assert flown.log["t"].iloc[-1] == pytest.approx(takes)
        assert [leg.end_condition_met for leg in flown.legs] == [True] * len(legs)


def test_the_factory_flies_the_written_files(written, flights):
    """The missions the factory flies are those `maresim trials design` writes, but for the seed and the
    [sensors] it adds. Planted: the factory flying its own copy with another speed (the first leg's u at 0.3 m/s)."""
    _, files = written
    for name, flight in flights.items():
        flown = {key: value for key, value in flight.mission.items() if key not in ("seed", "sensors")}
        assert flown == {key: value for key, value in files[name][0].items() if key != "seed"}, name
        assert set(flight.mission) - set(files[name][0]) == {"sensors"}


def test_surge_steps_span_distinct_steady_speeds(written, flights):
    """The true surge speed settles at each step: on the nominal plant within 0.02 m/s of the file's u (the
    controller's model is the plant's); on the true plant (damping off by 30 %) at 5 distinct levels at least
    0.1 m/s apart, from below a quarter of the top speed (mares.toml) to above three quarters, and back to rest.
    Planted: the steps held 2 s (not settled: 0.42 m/s off the file's u on the nominal plant); every step at the same
    fraction of the top speed (one level); the speeds written as fractions (u = 0.2 ... 0.8: the span misses
    three quarters of the top speed)."""
    mission = written[1]["surge_steps"][0]
    references = np.array([leg["horizontal"]["u"] for leg in mission["legs"]])
    nominal = synthetic_flights(["surge_steps"], plant_scale={}, noise=False)[0]
    assert np.abs(leg_means(nominal, "u", 3.0) - references).max() < 0.02
    steady = leg_means(flights["surge_steps"], "u", 3.0)
    settled = np.abs(steady - leg_means(flights["surge_steps"], "u", 1.0))
    assert settled.max() < 0.01, settled
    levels = np.sort(steady[references > 0])
    distinct = 1 + int(np.sum(np.diff(levels) > 0.1))
    assert distinct >= 5, levels
    assert levels[0] < 0.25 * TOP_SPEED and levels[-1] > 0.75 * TOP_SPEED
    assert abs(steady[-1]) < 0.02 and references[-1] == 0.0


def test_the_zigzag_swings_the_yaw_rate_both_ways(written, flights):
    """The true yaw rate changes sign at every heading step of the file (its sign follows each step's heading
    from the one before), peaking above 0.08 rad/s each way (measured 0.14 on the first, half-size, step, 0.25
    on the others), while the heading swings to at least 0.6 of the file's step on each side (measured 0.78) and
    the speed holds. Planted: every step to +20 deg (the rate changes sign once); the steps +-2 deg (peaks of
    0.014 rad/s)."""
    mission = written[1]["yaw_zigzag"][0]
    headings = np.array([leg["horizontal"]["heading_deg"] for leg in mission["legs"]])
    flight = flights["yaw_zigzag"]
    truth = flight.truth
    for index in range(1, len(headings)):
        rates = truth.loc[truth["leg"] == index, "r"].to_numpy()
        peak = rates.max() if headings[index] > headings[index - 1] else -rates.min()
        assert peak > 0.08, (index, peak)
    swung = np.degrees(leg_means(flight, "psi", 1.0))[1:]
    assert np.all(np.sign(swung) == np.sign(headings[1:])) and np.all(np.abs(swung) > 0.6 * np.abs(headings[1:]))
    speed = leg_means(flight, "u", 1.0)
    assert speed.min() > 0.5 * mission["legs"][0]["horizontal"]["u"]


def test_hover_steps_hover_and_reach_their_references(written, flights):
    """Heave and pitch steps are flown at rest: the true |u| stays below 0.05 m/s. Each heave step's true w
    settles within 0.01 m/s of the file's w on the nominal plant (measured 3e-10: the controller's model is
    the plant), and on the true plant with the file's sign at 0.5-1.5 of it (measured 0.97-1.15); each pitch
    step's pitch within 0.5 deg of the file's pitch_deg (measured 0.18 deg), and the depth within 0.1 m of the
    file's while pitching (measured 0.024 m). Planted: the hover legs at u = 0.3 m/s; the heave amplitude not
    bounded by the vertical pair (0.6 m/s, whose drag alone is more than the pair's 43 N)."""
    heave, pitch = (written[1][name][0] for name in ("heave_steps", "pitch_steps"))
    for name in ("heave_steps", "pitch_steps"):
        assert flights[name].truth["u"].abs().max() < 0.05
    heave_refs = np.array([leg["vertical"]["w"] for leg in heave["legs"]])
    nominal = synthetic_flights(["heave_steps"], plant_scale={}, noise=False)[0]
    assert np.abs(leg_means(nominal, "w", 2.0) - heave_refs).max() < 0.01
    moving = heave_refs != 0
    ratio = leg_means(flights["heave_steps"], "w", 2.0)[moving] / heave_refs[moving]
    assert np.all((ratio > 0.5) & (ratio < 1.5)), ratio
    pitch_refs = np.array([leg["vertical"]["pitch_deg"] for leg in pitch["legs"]])
    assert np.abs(np.degrees(leg_means(flights["pitch_steps"], "theta", 2.0)) - pitch_refs).max() < 0.5
    depth = pitch["legs"][0]["vertical"]["depth"]
    assert (flights["pitch_steps"].truth["z"] - depth).abs().max() < 0.1


def test_heave_at_speed_crosses_surge_and_heave(written, flights):
    """The heave at speed flies each heave step at speed: the true |u w| (what body lift Z_uw |u| w needs)
    reaches 0.6 of the file's u times each step's |w|, and the speed stays above half the file's u.
    Planted: the heave legs at u = 0 (no lift)."""
    mission = written[1]["heave_at_speed"][0]
    flight = flights["heave_at_speed"]
    truth = flight.truth
    for index, leg in enumerate(mission["legs"][1:], start=1):  # after the run-up from rest
        u_file, w_file = leg["horizontal"]["u"], leg["vertical"]["w"]
        rows = truth[truth["leg"] == index]
        assert rows["u"].min() > 0.5 * u_file
        if w_file:
            assert (rows["u"] * rows["w"]).abs().max() > 0.6 * u_file * abs(w_file)


#: The largest Cramer-Rao relative std each trial may leave on a coefficient it claims: about 3 x the largest measured
#: (surge 3.4e-4 on X_u, zig-zag 0.012 on Y_v, heave 0.079 on Z_w, pitch 0.032 on M_qq, heave at speed 0.0043 on Z_w).
CRAMER_RAO_BOUNDS = {"surge_steps": 0.001, "yaw_zigzag": 0.04, "heave_steps": 0.15, "pitch_steps": 0.1,
                     "heave_at_speed": 0.015}


def test_each_trial_determines_what_it_claims(written, flights):
    """The coefficients a trial's file says it identifies (its "# Identifies:" line) are determined by its own
    measurements: the Cramer-Rao bound (trial_factory.cramer_rao: the stated channels, rates and noise, 5 s
    multiple-shooting windows) of each is below the trial's bound in CRAMER_RAO_BOUNDS, relative to its true
    value. Planted: the surge steps all at half the top speed (X_u 0.070: the linear and quadratic terms then
    seen only as their sum at one speed); the heave steps at one amplitude (Z_w 0.215). Shorter windows leave less:
    X_u's bound from 2 s windows is above 10 times the 5 s one's. Planted: cramer_rao not passing its window on
    (the same bound for both)."""
    for name, flight in flights.items():
        claimed = re.search(r"^# Identifies: ([^.]*)\.", written[1][name][1], re.M).group(1).split(", ")
        std, _ = trial_factory.cramer_rao(flight, claimed)
        assert std.max() < CRAMER_RAO_BOUNDS[name], (name, dict(zip(claimed, std)))
    shorter, _ = trial_factory.cramer_rao(flights["surge_steps"], ["X_u"], window=2.0)
    longer, _ = trial_factory.cramer_rao(flights["surge_steps"], ["X_u"], window=5.0)
    assert shorter[0] > 10 * longer[0]  # shorter arcs, less of the drag's effect on x: 2.1 % against 0.034 %


def test_a_trial_at_one_steady_speed_cannot_separate_the_surge_damping(flights):
    """trial_factory.steady_surge started at the speed the true plant settles at leaves X_u and X_uu correlated
    beyond 0.9999 with a Cramer-Rao std above 100 % of X_u (measured 0.99999996, 539 %): the pair identify must
    flag; the surge steps separate them (std below 0.1 %, correlation below 0.999: measured 0.032 %, -0.993).
    Planted: the steady trial started at rest (its transient separates them: std 6 %)."""
    steady = synthetic_flights([trial_factory.steady_surge(start_speed=0.9363)])[0]
    std, correlation = trial_factory.cramer_rao(steady, ["X_u", "X_uu"])
    assert abs(correlation[0, 1]) > 0.9999 and std[0] > 1.0, (std, correlation)
    std, correlation = trial_factory.cramer_rao(flights["surge_steps"], ["X_u", "X_uu"])
    assert abs(correlation[0, 1]) < 0.999 and std.max() < 1e-3, (std, correlation)


def test_the_true_plant_is_the_scaled_file():
    """true_plant's coefficients are mares.toml's (read here) times TRUE_SCALE's factors, 20-50 % off; a
    coefficient's own factor replaces its group's. Planted: the quadratic factor applied to the linear group."""
    plant = true_plant()
    file_damping = MARES["damping"]
    assert plant.damping.linear.X_u == pytest.approx(file_damping["linear"]["X_u"] * TRUE_SCALE["linear_damping"])
    assert plant.damping.quadratic.N_rr == pytest.approx(file_damping["quadratic"]["N_rr"]
                                                         * TRUE_SCALE["quadratic_damping"])
    assert plant.added_mass.Z_wdot == pytest.approx(MARES["added_mass"]["Z_wdot"] * TRUE_SCALE["added_mass"])
    assert plant.rigid_body.net_buoyancy == pytest.approx(MARES["rigid_body"]["net_buoyancy"] * TRUE_SCALE["buoyancy"])
    assert plant.damping.lift.Z_uw == pytest.approx(file_damping["lift"]["Z_uw"] * TRUE_SCALE["lift"])
    assert all(0.2 - 1e-12 <= abs(factor - 1) <= 0.5 + 1e-12 for factor in TRUE_SCALE.values())
    one = true_plant({"linear_damping": 1.3, "X_u": 2.0, "center_of_gravity": 1.5})
    assert one.damping.linear.X_u == pytest.approx(2.0 * file_damping["linear"]["X_u"])
    assert one.damping.linear.N_r == pytest.approx(1.3 * file_damping["linear"]["N_r"])
    assert one.rigid_body.center_of_gravity[2] == pytest.approx(1.5 * MARES["rigid_body"]["center_of_gravity"][2])
    assert trial_factory.coefficient(one, "Y_uv") == file_damping["lift"]["Y_uv"]


def test_each_channel_has_its_stated_rate(flights):
    """From each channel's sample times (its non-NaN rows): the step between them is 1 / its rate, everywhere,
    from t = 0; the commands at every tick but the last (none after the end). Planted: the depth kept every 4th
    tick (12.5 Hz); the DVL's samples from t = 0.02 s."""
    for flight in flights.values():
        trial = flight.trial
        for channel, (rate, _) in CHANNEL_SENSORS.items():
            times = trial.samples(channel)["t"].to_numpy()
            assert times[0] == 0.0, channel
            assert np.allclose(np.diff(times), 1.0 / rate, rtol=0, atol=1e-9), channel
            assert len(times) == int(math.floor(trial.data["t"].iloc[-1] * rate + 1e-9)) + 1, channel
        for channel in COMMANDS:
            times = trial.samples(channel)["t"].to_numpy()
            assert np.allclose(np.diff(times), CONTROL_PERIOD, rtol=0, atol=1e-9) and len(times) == len(trial.data) - 1


def test_each_channel_has_its_stated_noise(flights):
    """Measured minus the true state, pooled over the trials: its standard deviation is the stated sigma within
    4 standard errors (sigma / sqrt(2 n)) and its mean zero within 4 sigma / sqrt(n); noise=False is exact; the
    commands are the flown ones exactly. Planted: the attitude sigma passed as radians to sigma_deg (0.0035
    deg: 57 x too small); the DVL's noise drawn with sigma 0.02."""
    for channel, (_, sigma) in CHANNEL_SENSORS.items():
        errors = []
        for flight in flights.values():
            samples = flight.trial.samples(channel)
            truth = flight.truth.set_index("t")[channel]
            errors.append(samples[channel].to_numpy() - truth.loc[samples["t"]].to_numpy())
        errors = np.concatenate(errors)
        n = len(errors)
        assert abs(errors.std() / sigma - 1) < 4 / math.sqrt(2 * n), (channel, errors.std(), sigma)
        assert abs(errors.mean()) < 4 * sigma / math.sqrt(n), channel
    for flight in flights.values():
        measured = flight.trial.data
        assert np.array_equal(measured[list(COMMANDS)].to_numpy()[:-1], flight.truth[list(COMMANDS)].to_numpy()[:-1])
    exact = synthetic_flights(["heave_steps"], noise=False)[0]
    for channel in STATE:
        samples = exact.trial.samples(channel)
        assert np.array_equal(samples[channel].to_numpy(),
                              exact.truth.set_index("t")[channel].loc[samples["t"]].to_numpy()), channel


def test_the_commands_replayed_through_the_true_plant_reproduce_the_flight(flights):
    """The trial's commands flown open loop (run_thrust_schedule) through the true plant from the true start
    give the flown true state to 1e-9 at every tick, over the whole of every trial: the trials hold everything
    identification needs. Through the nominal plant the same commands drift off by far more than the sensors'
    noise (the plant differs). Planted: the controllers' commands before the allocation (the surge steps'
    top step saturates the stern pair: x 73 m off by the end); the trial flown at the vehicle's 100 Hz with
    its commands logged at 50 Hz (every other one missing: x 102 m off)."""
    for name, flight in flights.items():
        replayed = replay(flight)
        for channel in STATE:
            error = np.abs(replayed[channel] - flight.truth[channel].to_numpy()).max()
            assert error < 1e-9, (name, channel, error)
    surge = flights["surge_steps"]
    commands = surge.trial.data[list(COMMANDS)].to_numpy()[:-1]
    from maresim.sim.openloop import run_thrust_schedule
    from maresim.sim.plant_settings import PlantSettings

    nominal = run_thrust_schedule(maresim.load_vehicle("mares"), commands, start=surge.start,
                                  settings=PlantSettings.for_control_period(CONTROL_PERIOD))
    assert np.abs(nominal["u"] - surge.truth["u"].to_numpy()).max() > 20 * CHANNEL_SENSORS["u"][1]


def test_the_replay_holds_for_lagged_thrusters_and_a_thrust_gain():
    """REMUS 100 (thrusters with a 0.1 s lag) against a plant delivering 0.85 of its thrust: the whole-trial and
    the 5 s windowed replays (each window from the true state, its thrusts' lag states from the delivered
    thrust) reproduce the flown state to 1e-9. Planted: the windows started with the lag states at zero, and
    the thrust gain left out of the replay's efficiency (each: the replay loses the pitch, past 89 deg within
    11 s)."""
    for flight in synthetic_flights(vehicle="remus100", plant_scale={"thrust": 0.85}, duration_scale=0.3,
                                    noise=False):
        assert flight.thrust_scale == 0.85
        whole, windows = replay(flight), trial_factory.windowed_replay(flight)
        for channel in STATE:
            assert np.abs(whole[channel] - flight.truth[channel].to_numpy()).max() < 1e-9, (flight.design.name, channel)
            error = np.abs(windows[channel] - flight.truth[channel].to_numpy()).max()
            assert error < 1e-9, (flight.design.name, channel, error)


def test_the_same_seed_gives_the_same_trials():
    """Flown again (the cache emptied) with the same seed the trials are equal, value for value; another seed
    gives other noise but the same commands' shape. Planted: the DVL's generator unseeded
    (np.random.default_rng())."""
    first = synthetic_trials(["heave_steps"], seed=3)
    trial_factory._CACHE.clear()
    again = synthetic_trials(["heave_steps"], seed=3)
    other = synthetic_trials(["heave_steps"], seed=4)
    assert first[0].data.equals(again[0].data)
    assert not np.allclose(first[0].data["u"].dropna(), other[0].data["u"].dropna())
    assert first[0].data.shape == other[0].data.shape


def test_the_factory_is_cheap():
    """A full set of trials, flown with the cache empty, takes a few seconds (the compile aside: one flight
    first). Planted: none (a budget, measured 1.7 s on the loaded 2-core machine)."""
    import time

    synthetic_flights(["heave_steps"], seed=11)
    trial_factory._CACHE.clear()
    start = time.perf_counter()
    synthetic_flights(seed=11)
    assert time.perf_counter() - start < 15.0


runner = CliRunner()


def test_cli_writes_the_trials(tmp_path):
    """`maresim trials design --out DIR` writes the five missions, design.json and README.md, and says so; `maresim
    validate` accepts each mission. Planted: the command writing nothing (design_trials called without the
    folder)."""
    result = runner.invoke(app, ["trials", "design", "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    names = sorted(path.name for path in (tmp_path / "t").iterdir())
    assert names == sorted(["README.md", "design.json", "heave_at_speed.toml", "heave_steps.toml", "pitch_steps.toml",
                            "surge_steps.toml", "yaw_zigzag.toml"])
    assert re.search(r"wrote 5 trials \(544 s in all\) and design.json into", result.output)
    for path in (tmp_path / "t").glob("*.toml"):
        checked = runner.invoke(app, ["validate", str(path)])
        assert checked.exit_code == 0 and "valid (" in checked.output, checked.output


def test_cli_refuses_bad_input_clearly(tmp_path):
    """An unknown vehicle, --out a file and a vehicle file without its gains file: exit 2 and one line naming
    it. Planted: no check of --out (the message is then a bare "cannot write the trials there: File exists")."""
    result = runner.invoke(app, ["trials", "design", "--out", str(tmp_path), "--vehicle", "nautilus"])
    assert result.exit_code == 2
    assert ("maresim: unknown vehicle 'nautilus': not a built-in vehicle (mares, remus100) and no such file"
            in result.output)
    afile = tmp_path / "afile"
    afile.write_text("x", encoding="utf-8")
    result = runner.invoke(app, ["trials", "design", "--out", str(afile)])
    assert result.exit_code == 2
    assert f"maresim: {afile}: is a file; expected a folder" in result.output
    lonely = tmp_path / "lonely.toml"
    lonely.write_text(builtin_vehicles()["mares"].read_text(encoding="utf-8"), encoding="utf-8")
    result = runner.invoke(app, ["trials", "design", "--out", str(tmp_path / "o"), "--vehicle", str(lonely)])
    assert result.exit_code == 2
    assert "the controller gains file is missing: looked for" in result.output and "lonely.gains.toml" in result.output
    with pytest.raises(InputError, match=r"time_scale = 0.0: must be a number in \[0.05, 20\]"):
        design_trials("mares", time_scale=0.0)
