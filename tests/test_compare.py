"""maresim.compare and maresim compare: trials replayed through a vehicle by multiple shooting (issue 21, section 2).

Each test checks against an independent source: the mission file (its vehicle, its current), a closed form of
the surge balance, the plant flown on its own by run_thrust_schedule from the true state. The bug planted in a
scratch copy to watch each fail is named in its docstring.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.errors import InputError
from maresim.model.packed import pack_vehicle
from maresim.model.plant import initial_state
from maresim.model.state import STATE_NAMES
from maresim.model.vehicle_file import load_vehicle
from maresim.sim.integrator import PlantSettings
from maresim.sim.openloop import APPLIED_COLUMNS, COMMAND_COLUMNS, piecewise_thrust, run_thrust_schedule
from maresim.trials import Trial, TrialSource, compare, read
from maresim.trials.replay import REPLAY_CHANNELS, ReplayProblem

#: The current of the approach mission (m/s, north, east, down): the estimate must find it.
CURRENT = (0.1, -0.15, 0.0)
#: A dive from 2 to 3 m saturating the vertical pair, while turning from 210 deg through 180 deg onto a
#: southbound line (the heading logged wrapped crosses +-180 deg), in a current.
APPROACH = {
    "name": "approach", "vehicle": "mares", "seed": 1, "max_time": 40.0,
    "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, -150.0]},
    "current": {"velocity": list(CURRENT)},
    "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 3.0},
              "horizontal": {"mode": "line", "start": [0.0, 30.0], "end": [-300.0, 30.0], "u": 0.6},
              "until": {"arrived": True}}],
}
#: A straight run at 0.5 m/s, long enough that each 20 s window settles to its steady surge speed.
STRAIGHT = {
    "name": "straight", "vehicle": "mares", "seed": 1, "max_time": 40.0,
    "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, 0.0]},
    "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
              "horizontal": {"mode": "line", "start": [0.0, 0.0], "end": [300.0, 0.0], "u": 0.5},
              "until": {"time": 40.0}}],
}


def wrapped(angle):
    return np.pi - np.mod(np.pi - np.asarray(angle), 2.0 * np.pi)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The two missions flown by maresim.run into run folders: {name: folder}."""
    root = tmp_path_factory.mktemp("compare")
    folders = {}
    for mission in (APPROACH, STRAIGHT):
        folders[mission["name"]] = root / mission["name"]
        maresim.run(mission, folders[mission["name"]], plots=False)
    return folders


def test_a_log_maresim_flew_fits_its_own_vehicle_on_every_channel(flown):
    """The approach run read back from its folder, its heading wrapped to (-pi, pi] as a sea log has it, against
    the mission's own vehicle with the current estimated: fit >= 99.9 % on every channel (measured: 100 - fit at
    most 4.3e-13 %, bound 1.5e-12), and the current estimated is the mission's to 1e-9 m/s (measured 6e-16).
    Planted: each thruster clipped on its own instead of maresim's pair allocation (theta's fit -3076 %); the
    current's drift on the time since the trial's start instead of since the window's (x's fit -103 %); psi's
    difference not wrapped (psi's fit far below 0)."""
    trial = read(flown["approach"])
    heading = trial.data["psi"].to_numpy()
    trial.data["psi"] = wrapped(heading)
    assert np.ptp(trial.data["psi"]) > 6.0 and np.ptp(heading) < np.pi  # the logged heading does cross +-180 deg
    comparison = compare(trial, "mares", window=10.0)
    figures = comparison.figures
    assert set(figures["channel"]) == set(REPLAY_CHANNELS) and set(figures["trial"]) == {"approach", "all"}
    assert (figures["samples"] == 4001).all()
    assert (figures["fit_percent"] >= 99.9).all(), figures
    assert (100.0 - figures["fit_percent"]).max() < 1.5e-12, figures
    np.testing.assert_allclose(comparison.current["approach"], CURRENT, atol=1e-9)
    assert comparison.problem.thrust_source == {"approach": "commanded"} and not comparison.stopped


def test_surge_damping_scaled_by_1_5_settles_at_the_closed_form_speed(flown):
    """The straight run (0.5 m/s) against MARES with X_u|u| 1.5 times the mission's: at the end of each 20 s
    window the replay has settled where the surge balance T + X_u u + 1.5 X_u|u| u|u| = 0 puts it, T the two
    horizontal thrusts logged (closed form; measured within 3e-4 m/s, the surge share of the net buoyancy
    as the pitch drifts; bound 1e-3), while the measured speed is the mission's 0.5 m/s; surge's fit falls from
    100 % against the vehicle itself to below 0 % (measured -42 %, RMSE 0.080 m/s), and the lateral channels,
    which surge damping does not reach on a straight run, stay exact. Planted: the replay flying the nominal
    vehicle whatever params it is given (0.5 m/s at the windows' ends)."""
    nominal = load_vehicle("mares")
    scaled = 1.5 * nominal.damping.quadratic.X_uu
    heavy = load_vehicle("mares", overrides={"damping.quadratic.X_uu": scaled})
    own, other = compare(flown["straight"], nominal), compare(flown["straight"], heavy)
    surge = {name: c.figures[(c.figures.trial == "straight") & (c.figures.channel == "u")].iloc[0]
             for name, c in (("own", own), ("other", other))}
    assert surge["own"].fit_percent > 99.9 and surge["other"].fit_percent < 0.0 and surge["other"].rmse > 0.05
    lateral = other.figures[other.figures.channel.isin(["y", "phi", "psi", "v", "p", "r"])]
    assert (lateral["rmse"] < 1e-12).all(), lateral
    data = read(flown["straight"]).data
    series = other.series[other.series.channel == "u"]
    X_u = nominal.damping.linear.X_u
    for end in (20.0, 40.0):
        at_end = series[series.t <= end + 1e-9].iloc[-1]  # the last sample of the window (the log ends at 40 s)
        thrust = float(data.loc[np.isclose(data.t, at_end.t - 0.01), ["f_port", "f_starboard"]].sum(axis=1).iloc[0])
        settled = (-X_u - math.sqrt(X_u ** 2 - 4.0 * scaled * thrust)) / (2.0 * scaled)
        assert at_end.measured == pytest.approx(0.5, abs=1e-3)
        assert at_end.simulated == pytest.approx(settled, abs=1e-3), (end, at_end.simulated, settled)


def open_loop_trial():
    """MARES flown open loop at 50 Hz on surge thrust 3 N per thruster, stepped to 10 N at 19 s (so the speed
    climbs through the restart at 20 s), from 5 m; the trial has the state at 50 Hz but u only at 5 Hz (at 0.1 +
    0.2 k s, none at the restart), and no x or y. Returns (trial, the full log, the commands, the settings)."""
    settings = PlantSettings(step=0.01, control_period=0.02)
    commands = piecewise_thrust([(0.0, (3.0, 3.0, 0.0, 0.0)), (19.0, (10.0, 10.0, 0.0, 0.0))], 40.0,
                                settings.control_period)
    log = run_thrust_schedule(pack_vehicle(load_vehicle("mares")), commands,
                              start=initial_state(position=(0.0, 0.0, 5.0)), settings=settings)
    kept = [name for name in ("t", *REPLAY_CHANNELS, *COMMAND_COLUMNS) if name not in ("x", "y")]
    data = pd.DataFrame({name: log[name] for name in kept})
    data.loc[np.arange(len(data)) % 10 != 5, "u"] = np.nan
    return Trial("steps", data, TrialSource(path="synthetic", format="csv", columns={})), log, commands, settings


def test_each_window_restarts_from_the_measured_state_at_its_start():
    """Replayed through MARES with X_u|u| x 1.5, the second window (from 20 s) equals that vehicle flown alone by
    run_thrust_schedule from the true state at 20 s, channel by channel at every sample (measured: within 8.4e-4
    m/s on u, whose start is interpolated between its 5 Hz samples at 19.9 and 20.1 s; bound 2e-3), though the
    first window ended 0.09 m/s off. A trial without x or y: both not compared, listed as missing. Planted: a
    window started from the end of the one before (0.09 m/s); from the measurements 0.02 s early (3.3e-3)."""
    trial, log, commands, settings = open_loop_trial()
    scaled = 1.5 * load_vehicle("mares").damping.quadratic.X_uu
    heavy = load_vehicle("mares", overrides={"damping.quadratic.X_uu": scaled})
    problem = ReplayProblem.of([trial], window=20.0)
    assert problem.missing == {"steps": ("x", "y")} and problem.channels == REPLAY_CHANNELS[2:]
    np.testing.assert_allclose(problem.window_starts["steps"], [0.0, 20.0])
    simulated = problem.simulate(pack_vehicle(heavy))
    restart = 1000  # the tick at 20 s
    alone = run_thrust_schedule(pack_vehicle(heavy), commands[restart:],
                                start=np.array([log[name][restart] for name in STATE_NAMES]), settings=settings)
    tolerance = {"u": 2e-3, "z": 3e-3, "theta": 1.3e-3, "w": 4e-4, "q": 9e-4}
    for channel in problem.channels:
        block = problem.blocks[("steps", channel)]
        t, values = problem.times[block], simulated[block]
        after = t > 20.0 + 1e-9
        expected = np.interp(t[after], alone.t + 20.0, alone[channel])
        np.testing.assert_allclose(values[after], expected, atol=tolerance.get(channel, 1e-6), err_msg=channel)
    u = problem.blocks[("steps", "u")]
    before = np.isclose(problem.times[u], 19.9)
    assert abs(simulated[u][before][0] - problem.measured[u][before][0]) > 0.05


@pytest.mark.parametrize("change, expected", [
    (lambda data: data.drop(columns=list(COMMAND_COLUMNS)), "no thrust channel; expected the commanded thrusts"),
    (lambda data: data.drop(columns=list(COMMAND_COLUMNS[1:])),
     "has f_port_cmd but no f_starboard_cmd, f_fore_cmd, f_aft_cmd"),
])
def test_a_trial_without_a_full_set_of_thrusts_is_refused(change, expected):
    """Planted: a missing thruster replayed as 0 N (no error)."""
    trial, *_ = open_loop_trial()
    broken = Trial("steps", change(trial.data), trial.source)
    with pytest.raises(InputError, match="trial 'steps' \\(synthetic\\): " + expected):
        compare(broken, "mares")


@pytest.mark.parametrize("arguments, expected", [
    ({"window": 0.0}, "window = 0.0: must be a number of seconds > 0"),
    ({"window": -5}, "window = -5: must be a number of seconds > 0"),
    ({"window": float("nan")}, "window = nan: must be a number of seconds > 0"),
    ({"window": 60.0}, "trial 'steps' \\(synthetic\\): its thrust spans 40 s \\(t = 0 ... 40 s at 0.02 s\\); expected "
                       "at least one window of 60 s"),
    ({"vehicle": "nosuch"}, "unknown vehicle 'nosuch': not a built-in vehicle"),
    ({"current": (0.1, 0.2)}, "current = \\(0.1, 0.2\\): expected a constant \\(x, y, z\\) in m/s"),
])
def test_bad_arguments_are_refused_naming_the_value(arguments, expected):
    """Planted: window <= 0 let through (ZeroDivisionError, not InputError); the length check dropped (a 40 s
    trial replayed in one window of 60 s without a word)."""
    trial, *_ = open_loop_trial()
    arguments = {"vehicle": "mares", **arguments}
    with pytest.raises(InputError, match=expected):
        compare(trial, arguments.pop("vehicle"), **arguments)


def test_the_command_writes_compare_json_and_png(flown, tmp_path):
    """maresim compare TRIAL --vehicle V --current X,Y,Z writes compare.json with the issue's structure (the
    figures of the trial and of all, what was replayed) and compare.png, and prints the table; a bad --current
    exits 2 naming it. Planted: the given current ignored (estimated instead: "current": "estimated")."""
    runner = CliRunner()
    out = tmp_path / "cmp"
    current = ",".join(str(value) for value in CURRENT)
    result = runner.invoke(app, ["compare", str(flown["approach"]), "--vehicle", "mares", "--window", "10",
                                 "--current", current, "--out", str(out)])
    assert result.exit_code == 0, result.output
    written = json.loads((out / "compare.json").read_text())
    assert set(written) == {"trials", "all", "replay"}
    channels = written["trials"]["approach"]["channels"]
    assert set(channels) == set(REPLAY_CHANNELS) and set(written["all"]["channels"]) == set(REPLAY_CHANNELS)
    assert all(entry["fit_percent"] > 99.9 and entry["rmse"] < 1e-9 for entry in channels.values())
    assert written["replay"]["current"] == list(CURRENT) and written["replay"]["window"] == 10.0
    assert written["trials"]["approach"]["thrust"] == "commanded" and written["trials"]["approach"]["windows"] == 4
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "approach" in result.output and "fit %" in result.output and "compare.json" in result.output
    bad = runner.invoke(app, ["compare", str(flown["approach"]), "--vehicle", "mares", "--current", "0.1,x",
                              "--out", str(tmp_path / "bad")])
    assert bad.exit_code == 2 and "--current = '0.1,x': expected three numbers X,Y,Z" in bad.output


def test_the_thrusters_lag_applies_across_restarts_and_a_delivered_thrust_is_flown_as_delivered():
    """MARES with a 0.5 s lag on every thruster, flown open loop on thrust steps (one 0.1 s before the restart at
    10 s, one 0.05 s before the one at 20 s: the lag's state is mid-way there): replayed from its commands
    through that vehicle, every channel fits (measured: 100 - fit at most 1.3e-13 %, bound 5e-13); from its
    delivered thrust alone (thrust "delivered", flown without the lag, held between the 50 Hz samples) within
    1 % (measured 99.09 % at worst). Planted: the lag's state restarted from the command at each window instead
    of carried (x's fit 92 %); the delivered thrust flown through the lag again (x's fit 91 %)."""
    lagged = load_vehicle("mares", overrides={f"thrusters[{k}].time_constant": 0.5 for k in range(4)})
    settings = PlantSettings(step=0.01, control_period=0.02)
    commands = piecewise_thrust([(0.0, (3.0, 3.0, 1.0, 1.0)), (9.9, (20.0, 10.0, -2.0, 1.0)),
                                 (19.95, (3.0, 5.0, 2.0, 2.0))], 30.0, settings.control_period)
    log = run_thrust_schedule(pack_vehicle(lagged), commands, start=initial_state(position=(0.0, 0.0, 5.0)),
                              settings=settings)
    data = pd.DataFrame({name: log[name] for name in ("t", *REPLAY_CHANNELS, *COMMAND_COLUMNS, *APPLIED_COLUMNS)})
    source = TrialSource(path="synthetic", format="csv", columns={})
    commanded = compare(Trial("lag", data, source), lagged, window=10.0)
    assert (100.0 - commanded.figures["fit_percent"]).max() < 5e-13, commanded.figures
    delivered = compare(Trial("lag", data.drop(columns=list(COMMAND_COLUMNS)), source), lagged, window=10.0)
    assert delivered.problem.thrust_source == {"lag": "delivered"}
    assert (delivered.figures["fit_percent"] > 99.0).all(), delivered.figures


def test_the_figures_over_all_trials_are_those_of_every_sample_together():
    """Two trials (the open-loop run, and its first 30 s) against MARES with X_u|u| x 1.5: each channel's "all"
    RMSE is the root of the sample-weighted mean of the trials' squared RMSEs, and its fit is the formula's over
    the samples of both (computed here from the series, one mean). Planted: "all" as the mean of the trials'
    figures (u's RMSE 1.2 % off)."""
    trial, *_ = open_loop_trial()
    shorter = Trial("first", trial.data[trial.data.t <= 30.0].reset_index(drop=True), trial.source)
    scaled = 1.5 * load_vehicle("mares").damping.quadratic.X_uu
    comparison = compare([trial, shorter], load_vehicle("mares", overrides={"damping.quadratic.X_uu": scaled}))
    figures, series = comparison.figures, comparison.series
    for channel in ("u", "z", "theta"):
        rows = figures[figures.channel == channel].set_index("trial")
        weighted = (rows.loc[["steps", "first"], "rmse"] ** 2 * rows.loc[["steps", "first"], "samples"]).sum()
        assert rows.loc["all", "samples"] == rows.loc["steps", "samples"] + rows.loc["first", "samples"]
        assert rows.loc["all", "rmse"] == pytest.approx(math.sqrt(weighted / rows.loc["all", "samples"]), rel=1e-12)
        both = series[series.channel == channel]
        fit = 100 * (1 - np.linalg.norm(both.measured - both.simulated)
                     / np.linalg.norm(both.measured - both.measured.mean()))
        assert rows.loc["all", "fit_percent"] == pytest.approx(fit, rel=1e-12)
        assert rows.loc["steps", "fit_percent"] != pytest.approx(rows.loc["first", "fit_percent"], rel=1e-3)
