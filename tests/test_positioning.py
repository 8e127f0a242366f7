"""Flying on acoustic fixes (section IV): estimator, faults of the positioning, and control on the estimate.

Positioning as in the paper (0.5 Hz, sigma 1.5 m) unless a test says otherwise; figures on the true
state, on every one of three seeds. Measured values are in the comments.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from maresim.mission.loading import mission_from_dict
from maresim.missions import PAPER_MISSIONS
from maresim.report.experiments import true_path_error
from maresim.flight.mission_run import fly
from truth import signed_laps

SEEDS = (1, 2, 3)
PAPER_POSITIONING = {"rate_hz": 0.5, "sigma": 1.5}
INTO_CURRENT = np.arctan2(0.3, 0.2) + np.pi


def fly_paper(name: str, seed: int, positioning: dict | None = None, **sections):
    data = tomllib.loads((PAPER_MISSIONS / name).read_text())
    data["seed"] = seed
    data["positioning"] = {**PAPER_POSITIONING, **(positioning or {})}
    data.update(sections)
    return fly(mission_from_dict(data, source=name, base_dir=PAPER_MISSIONS))


def line_tracking(result):
    """(time within 2 m for good, true cross-track RMS and max from then on)."""
    log = result.log
    cross = true_path_error(log, result.legs)[:-1]  # the last row is the final state
    outside = np.where(np.abs(cross) > 2.0)[0]
    settled = int(outside[-1]) + 1 if len(outside) else 0
    after = cross[settled:]
    return float(log.t[settled]), float(np.sqrt(np.mean(after ** 2))), float(np.abs(after).max())


def estimation_error(result):
    log = result.log
    return np.hypot(log["x_est"] - log["x"], log["y_est"] - log["y"])


@pytest.fixture(scope="module")
def lines():
    return {seed: fly_paper("line.toml", seed) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_line_on_acoustic_fixes(lines, seed):
    settled, rms, largest = line_tracking(lines[seed])
    assert lines[seed].status == "completed"
    assert settled <= 170.0  # 100-118 s
    assert rms <= 1.0 and largest <= 2.5  # 0.32-0.47 m, 2.0 m


def _turned_line(seed: int, angle_deg: float):
    turn = np.radians(angle_deg)
    rotate = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    start, end = rotate @ [0.0, 50.0], rotate @ [300.0, 50.0]
    legs = [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
             "horizontal": {"mode": "line", "start": start.tolist(), "end": end.tolist(), "u": 0.5},
             "until": {"arrived": True}}]
    result = fly_paper("line.toml", seed, legs=legs, start={"position": [0.0, 0.0, 2.0],
                                                            "attitude_deg": [0.0, 0.0, angle_deg]})
    return line_tracking(result)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("angle", [180.0, 90.0])  # due south; x1 = x2 (due east)
def test_turned_lines_on_acoustic_fixes(seed, angle):
    settled, rms, largest = _turned_line(seed, angle)
    assert settled <= 170.0 and rms <= 1.0 and largest <= 2.5


@pytest.mark.parametrize("seed", SEEDS)
def test_station_keeping_on_acoustic_fixes(seed):
    log = fly_paper("station.toml", seed).log
    reached = log.t[int(np.argmax(log["guidance_phase"] == 2))]
    holding = log.t >= reached + 60.0
    distance = np.hypot(log["x"] - 50.0, log["y"] - 30.0)[holding]
    heading_error = np.degrees(np.angle(np.exp(1j * (log["psi"][holding] - INTO_CURRENT))))
    assert np.sqrt(np.mean(distance ** 2)) <= 1.2  # 0.57-0.64 m
    assert np.percentile(distance, 95) <= 2.0 and distance.max() <= 3.0  # 0.90-1.03 m, 1.0-1.3 m
    assert abs(heading_error.mean()) <= 3.0 and np.abs(heading_error).max() <= 25.0  # 0.05-0.37, 12-18 deg


def _circle_errors(result):
    log = result.log
    first = int(np.argmax(log["guidance_phase"] == 2))
    radial = true_path_error(log, result.legs)[first:-1]
    return float(np.sqrt(np.mean(radial ** 2))), float(np.abs(radial).max())


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("law, rms_limit, max_limit", [("paper", 3.5, 7.0), ("feedforward", 1.5, 3.5)])
def test_circle_on_acoustic_fixes(seed, law, rms_limit, max_limit):
    legs = [{"name": "circle", "vertical": {"mode": "depth", "depth": 25.0},
             "horizontal": {"mode": "circle", "center": [25.0, 0.0], "radius": 5.0, "u": 0.5, "law": law},
             "until": {"laps": 6}}]
    rms, largest = _circle_errors(fly_paper("circle.toml", seed, legs=legs))
    assert rms <= rms_limit and largest <= max_limit  # paper 1.71-1.76 / 3.8-4.3 m; improved 0.63-0.70 / 2.0-2.3 m


@pytest.mark.parametrize("seed", SEEDS)
def test_estimator_accuracy(lines, seed):
    log = lines[seed].log
    error = estimation_error(lines[seed])
    after = (log.t >= 60.0) & np.isfinite(error)
    assert np.sqrt(np.mean(error[after] ** 2)) <= 1.0  # 0.29-0.43 m
    station = fly_paper("station.toml", seed).log  # in the paper's current of [0.2, 0.3] m/s
    current_error = np.hypot(station["current_x_est"] - station["current_x"],
                             station["current_y_est"] - station["current_y"])
    settled = (station.t >= 120.0) & np.isfinite(current_error)
    assert current_error[settled].max() <= 0.03  # 0.0075-0.0146 m/s


@pytest.mark.parametrize("seed", SEEDS)
def test_estimator_consistency_in_a_varying_current(seed):
    """The true position lies in the filter's own 2-sigma ellipse in 80-95 % of the ticks (86.5 % ideal).

    Consistency is checked where the filter's model is the truth's: a current that varies as a
    Gauss-Markov process, with the current process noise matched to it. In the paper's constant
    current the default filter is conservative (measured 84-99 % inside).
    """
    legs = [{"name": "hold", "vertical": {"mode": "pitch", "pitch_deg": 0.0},
             "horizontal": {"mode": "goto", "target": [50.0, 30.0], "u": 0.5}}]
    current = {"velocity": [0.2, 0.3, 0.0],
               "variation": {"speed_sigma": 0.05, "direction_sigma_deg": 10.0, "time_constant": 300.0}}
    log = fly_paper("station.toml", seed, max_time=1200.0, legs=legs, current=current,
                    estimator={"position_noise": 0.005, "current_noise": 0.004}).log
    after = (log.t >= 60.0) & np.isfinite(log["x_est"])
    normalised = (((log["x_est"] - log["x"]) / log["sigma_x"]) ** 2
                  + ((log["y_est"] - log["y"]) / log["sigma_y"]) ** 2)[after]
    inside = np.mean(normalised <= 4.0)
    assert 0.80 <= inside <= 0.95  # 0.835-0.885 on seeds 1-5


@pytest.mark.parametrize("seed", SEEDS)
def test_outliers_are_rejected_without_harming_the_tracking(lines, seed):
    wild = fly_paper("line.toml", seed, positioning={"outlier_probability": 0.05, "outlier_size": [50.0, 700.0]})
    log = wild.log
    status, outlier = log.labels("fix_status"), log["fix_outlier"] == 1.0
    received = (status == "accepted") | (status == "rejected")
    assert np.count_nonzero(received & outlier) >= 10  # 19-21 wild fixes per run
    assert np.mean(status[received & outlier] == "rejected") >= 0.99  # 1.0
    assert np.mean(status[received & ~outlier] == "rejected") <= 0.05  # 0.0
    assert line_tracking(wild)[1] <= 1.2 * line_tracking(lines[seed])[1]  # ratio 0.96-1.03


@pytest.mark.parametrize("seed", SEEDS)
def test_dropout_and_latency(lines, seed):
    reference = line_tracking(lines[seed])[1]
    assert line_tracking(fly_paper("line.toml", seed, positioning={"dropout": 0.3}))[1] <= 1.5 * reference  # 1.05-1.25
    assert line_tracking(fly_paper("line.toml", seed, positioning={"latency": 1.0}))[1] <= 1.2 * reference  # 1.00-1.01


@pytest.mark.parametrize("seed", SEEDS)
def test_outage_of_120_s_during_a_line(seed):
    outage = (200.0, 320.0)
    result = fly_paper("line.toml", seed, positioning={"outages": [list(outage)]})
    log = result.log
    during = (log.t >= outage[0]) & (log.t < outage[1])
    sigma = np.hypot(log["sigma_x"], log["sigma_y"])[during]
    assert np.all(np.diff(sigma) > 0.0)  # grows monotonically without fixes
    error_x, error_y = (log["x_est"] - log["x"])[during], (log["y_est"] - log["y"])[during]
    within = (np.abs(error_x) <= 3.0 * log["sigma_x"][during]) & (np.abs(error_y) <= 3.0 * log["sigma_y"][during])
    assert np.mean(within) >= 0.99
    cross = np.abs(log["y"] - 50.0)
    after = log.t >= outage[1]
    outside = np.where(cross[after] > 2.0)[0]
    back = log.t[after][outside[-1] + 1] - outage[1] if len(outside) else 0.0
    assert back <= 60.0


FAULT_LEGS = [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
               "horizontal": {"mode": "line", "start": [0.0, 50.0], "end": [300.0, 50.0], "u": 0.5},
               "until": {"arrived": True}}]


def test_thruster_failure_with_abort_ends_safely():
    result = fly_paper("line.toml", 1, safety={"on_fault": "abort"},
                       faults=[{"kind": "thruster", "time": 200.0, "thruster": "port", "efficiency": 0.0}])
    log = result.log
    verdict = log.labels("supervisor")
    aborted = np.where(verdict != "normal")[0]
    assert result.status == "aborted" and "thruster fault" in result.message
    assert log.t[aborted[0]] - 200.0 <= 0.01 + 1e-9  # within one control period
    assert set(verdict[aborted]) == {"thruster fault"}
    depth = log["z"][aborted]
    assert depth[-1] <= 0.3 and depth[-1] < depth[0] - 1.0  # the positively buoyant vehicle rose
    assert np.all(log["f_port_cmd"][aborted[:-1]] == 0.0)  # safe action: thrust off
    state = np.column_stack([log[name] for name in ("x", "y", "z", "u", "w")])
    assert np.all(np.isfinite(state)) and np.allclose(np.diff(log.t), 0.01)  # the log is complete


@pytest.mark.parametrize("seed", SEEDS)
def test_thruster_failure_with_continue_is_flown_and_reported_honestly(seed):
    """A dead port thruster at 200 s, on_fault = "continue": the vehicle can no longer make way and stalls.

    The estimator's model still believes in the commanded thrust, drifts, and has every fix gated out
    until it re-initialises; afterwards it follows the truth again, so the line is not 'arrived' by a
    runaway estimate (it was, before the re-initialisation existed).
    """
    from maresim.flight.mission_run import summary_of

    result = fly_paper("line.toml", seed, faults=[{"kind": "thruster", "time": 200.0, "thruster": "port",
                                                   "efficiency": 0.0}])
    log = result.log
    leg = summary_of(result)["legs"][0]
    assert result.status == "time_limit" and not leg["end_condition_met"]  # stalled near x = 55 m
    assert set(log.labels("supervisor")) == {"normal"}
    assert leg["estimator_resets"] >= 1  # 1 on each seed
    error = estimation_error(result)
    after = (log.t >= 260.0) & np.isfinite(error)
    assert np.sqrt(np.mean(error[after] ** 2)) <= 1.5  # 0.82-0.91 m
    assert log["x"][-1] < 60.0 and abs(log["x_est"][-2] - log["x"][-2]) < 3.0


def test_exceeding_the_safety_depth_ends_the_mission():
    data = tomllib.loads((PAPER_MISSIONS / "vertical.toml").read_text())
    data["safety"] = {"max_depth": 1.0}
    result = fly(mission_from_dict(data, source="vertical", base_dir=PAPER_MISSIONS))
    log = result.log
    first = int(np.argmax(log.labels("supervisor") == "depth limit"))
    assert result.status == "aborted" and "depth limit" in result.message
    assert log["z"][first] > 1.0 and log["z"][first - 1] <= 1.0  # the first tick beyond the limit
    assert log["z"][-1] <= 0.3  # floated up


def test_same_seed_same_log_and_other_seeds_other_noise():
    first = fly_paper("station.toml", 7, positioning={"dropout": 0.2, "outlier_probability": 0.05}).log
    again = fly_paper("station.toml", 7, positioning={"dropout": 0.2, "outlier_probability": 0.05}).log
    other = fly_paper("station.toml", 8, positioning={"dropout": 0.2, "outlier_probability": 0.05}).log
    assert np.array_equal(first.data, again.data, equal_nan=True)
    fixes = np.isfinite(first["fix_x"]) & np.isfinite(other["fix_x"])
    assert fixes.sum() > 50 and not np.allclose(first["fix_x"][fixes], other["fix_x"][fixes])


@pytest.mark.parametrize("seed, direction", [(1, "ccw"), (2, "cw"), (3, "ccw")])
def test_laps_on_acoustic_fixes_are_the_laps_flown(seed, direction):
    """`until.laps = 6` on fixes ends after six true laps in the asked direction.

    Catches a lap counter that adds the size of every jump of the estimate (it ended after 5.36-5.41
    true laps), and one that counts against the direction. Measured 5.995-6.000 true laps after the
    first proximity tick (seeds 1-3).
    """
    center = (25.0, 0.0)
    legs = [{"name": "circle", "vertical": {"mode": "depth", "depth": 25.0},
             "horizontal": {"mode": "circle", "center": list(center), "radius": 5.0, "u": 0.5,
                            "direction": direction},
             "until": {"laps": 6}}]
    result = fly_paper("circle.toml", seed, legs=legs)
    log = result.log
    assert result.status == "completed"
    proximity = np.argmax(log.labels("guidance_phase") == "proximity")
    laps = signed_laps(log["x"][proximity:], log["y"][proximity:], center, direction)
    assert 5.9 <= laps <= 6.1


TOO_DEEP = """
name = "too-deep"
seed = 1
max_time = 120.0
[start]
position = [0.0, 0.0, 0.0]
attitude_deg = [0.0, 0.0, 0.0]
[safety]
max_depth = 30.0
[[legs]]
name = "dive"
vertical = { mode = "heave", w = 0.5 }
until = { depth = 40.0 }
"""


def test_an_abort_stays_an_abort_when_max_time_ends_the_safe_action(tmp_path):
    """A depth-limit abort whose float-up is cut short by max_time is reported as aborted, exit 3.

    Catches the run reported as status "time_limit" (exit 0, a sweep pass) with the leg's end time
    moved to max_time: the abort must keep the time it happened.
    """
    from typer.testing import CliRunner

    from maresim.cli import app

    result = fly(mission_from_dict(tomllib.loads(TOO_DEEP), source="too-deep", base_dir=None))
    log = result.log
    aborted = np.flatnonzero(log.labels("supervisor") != "normal")
    assert result.status == "aborted" and "depth limit" in result.message
    assert log["z"][aborted[0]] > 30.0 >= log["z"][aborted[0] - 1]
    assert result.legs[0].end_time == pytest.approx(log.t[aborted[0]], abs=1e-9)
    assert log.t[-1] == pytest.approx(120.0) and log["z"][-1] > 0.3  # max_time came before the surface
    path = tmp_path / "too_deep.toml"
    path.write_text(TOO_DEEP)
    assert CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"]).exit_code == 3
