"""The experiments of section IV flown on the true state: the acceptance figures of the controllers.

Thresholds are the issue's pass figures; the measured values (in comments) show the margin. The figures
are measured by maresim.report.experiments, as `maresim reproduce` measures them for its report.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from maresim.mission.loading import load_mission, mission_from_dict
from maresim.mission.schema import Current
from maresim.report.experiments import (circle_figures, cross_track_along_path, largest_spread, line_figures,
                                        saturated_fraction, station_figures, vertical_figures)
from maresim.flight.mission_run import fly
from truth import signed_laps

PAPER = Path(__file__).parents[1] / "missions" / "paper"
MODEL_ERROR = {"plant": {"scale": {"linear_damping": 1.3, "quadratic_damping": 1.3, "added_mass": 0.8}}}


def run(name: str, overrides: dict | None = None, current=None, model_error: bool = False):
    loaded = load_mission(PAPER / name, overrides=overrides)
    if current is not None:
        loaded = dataclasses.replace(loaded, mission=dataclasses.replace(loaded.mission, current=Current(velocity=current)))
    if model_error:
        data = tomllib.loads((PAPER / name).read_text())
        loaded = mission_from_dict({**data, **MODEL_ERROR}, source=str(PAPER / name), base_dir=PAPER)
    return fly(loaded)


@pytest.fixture(scope="module")
def vertical():
    return run("vertical.toml")


def test_vertical_controller_2(vertical):
    figures = vertical_figures(vertical)
    assert vertical.status == "completed"
    assert figures["dive_time"] <= 5.0  # 3.35 s
    assert figures["overshoot"] <= 0.2  # 0.173 m
    assert figures["settle_5cm"] <= 3.0  # 2.1 s
    assert figures["depth_rms"] <= 0.01 and figures["depth_max"] <= 0.02  # 0.0023, 0.0093 m
    step_sizes = [10.0, 20.0, 20.0, 10.0]  # 0 -> 10 -> -10 -> 10 -> 0 deg
    for size, settle in zip(step_sizes, figures["pitch_settle"]):
        assert settle <= (7.0 if size == 10.0 else 12.0)  # 5.3, 5.9, 5.9, 5.3 s
    assert max(figures["pitch_final_error"]) <= 0.2  # 0.05 deg


def test_vertical_saturation_only_in_the_dive(vertical):
    switch = vertical.legs[1].start_time
    assert saturated_fraction(vertical, vertical.log.t >= switch) <= 0.05  # 0.0
    assert saturated_fraction(vertical, vertical.log.t < switch) <= 0.1  # 0.078 of the dive


def test_vertical_controller_1_backstepping():
    overrides = {f"legs[{i}].vertical.controller": "backstepping" for i in range(1, 6)}
    result = run("vertical.toml", overrides)
    figures = vertical_figures(result)
    assert result.status == "completed"
    assert figures["overshoot"] <= 1.0  # 0.58 m
    assert figures["depth_rms"] <= 0.25  # 0.033 m


def _velocity_step(vertical, horizontal):
    data = dict(name="step", vehicle="mares", seed=1, max_time=15.0,
                start=dict(position=[0.0, 0.0, 10.0], attitude_deg=[0.0, 0.0, 0.0]),
                legs=[dict(name="step", vertical=vertical, horizontal=horizontal)])
    return fly(mission_from_dict(data, source="step", base_dir=None)).log


@pytest.mark.parametrize("vertical, horizontal, column, k_e", [
    (dict(mode="velocity", w=0.1, q=0.02), dict(mode="velocity", u=0.0, r=0.0), "V_vertical", 2.0),
    (dict(mode="velocity", w=0.0, q=0.0), dict(mode="velocity", u=0.3, r=0.05), "V_horizontal", 1.0),
])
def test_lyapunov_function_decays_as_designed(vertical, horizontal, column, k_e):
    log = _velocity_step(vertical, horizontal)
    lyapunov, t = log[column][:-1], log.t[:-1]
    assert np.diff(lyapunov).max() <= 1e-9  # 1e-12
    alive = lyapunov > 1e-6 * lyapunov[0]
    ratio = lyapunov[alive] / (lyapunov[0] * np.exp(-2.0 * k_e * t[alive]))
    assert ratio.min() >= 0.8 and ratio.max() <= 1.2  # 0.92-1.04 vertical, 0.97-1.00 horizontal
    assert t[alive][-1] > 3.0  # the comparison covered the decay


@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.0, 0.2, 0.0), (0.0, -0.2, 0.0)])
def test_line_following(current):
    result = run("line.toml", current=current)
    converged, rms, largest, _ = line_figures(result)
    assert result.status == "completed"
    assert converged <= 200.0  # 120, 97, 170 s
    assert rms <= 0.05 and largest <= 0.1  # below 1e-3 m
    assert saturated_fraction(result) <= 0.05


def _rotated(angle_deg: float, current):
    """line.toml with its start, line and current turned by angle about the origin."""
    turn = np.radians(angle_deg)
    rotate = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    start, end = rotate @ [0.0, 50.0], rotate @ [300.0, 50.0]
    c = rotate @ np.asarray(current[:2])
    overrides = {"start.attitude_deg": [0.0, 0.0, angle_deg],
                 "legs[0].horizontal.start": [float(v) for v in start],
                 "legs[0].horizontal.end": [float(v) for v in end]}
    return run("line.toml", overrides, current=(float(c[0]), float(c[1]), 0.0))


@pytest.mark.parametrize("angle", [180.0, 90.0])
def test_line_turned_south_or_east_flies_the_same(angle):
    current = (0.0, 0.2, 0.0)
    reference = line_figures(run("line.toml", current=current))[3]
    turned = line_figures(_rotated(angle, current))[3]
    count = min(len(reference), len(turned))
    assert np.nanmax(np.abs(turned[:count] - reference[:count])) <= 0.01


def test_line_speeds_give_the_same_path_in_space():
    """Fig. 17: with eq. (50) scaling the cross-track curves against distance travelled nearly coincide."""
    curves = []
    for speed in ("0.50", "0.75", "1.00"):
        result = run(f"line_speeds/line_u{speed}.toml")
        curves.append(cross_track_along_path(result))
        assert result.status == "completed"
        assert saturated_fraction(result) <= 0.05  # 0.0, 0.003, 0.041
    spread = largest_spread(curves)
    assert spread.max() <= 1.2  # 0.80 m


@pytest.mark.parametrize("speed", [0.5, 0.8])
@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_circle_paper_law(speed, direction):
    result = run("circle.toml", {"legs[0].horizontal.u": speed, "legs[0].horizontal.direction": direction})
    rms, largest, in_proximity, depth_rms = circle_figures(result)
    assert rms <= 3.5 and largest <= 7.0  # 1.62-1.69 m, 3.4-3.8 m
    assert depth_rms <= 0.01  # 0.0011 m
    assert in_proximity >= 0.9  # 1.0
    if speed == 0.5:  # the mission as shipped; at 0.8 m/s the turn asks for more yaw moment than the
        assert saturated_fraction(result) <= 0.05  # stern pair has (0.0 here; 28-29 % at 0.8 m/s)


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_circle_improved_law(direction):
    result = run("circle.toml", {"legs[0].horizontal.law": "feedforward", "legs[0].horizontal.direction": direction})
    rms, largest, _, _ = circle_figures(result)
    assert rms <= 1.0 and largest <= 2.5  # 0.57-0.60 m, 2.0 m (the entry into proximity)


def test_station_keeping_in_a_current():
    result = run("station.toml")
    reached, distance, heading_error = station_figures(result)
    assert reached <= 100.0  # 74.6 s
    assert np.sqrt(np.mean(distance ** 2)) <= 0.15  # 0.029 m
    assert np.percentile(distance, 95) <= 0.25  # 0.078 m
    assert abs(heading_error.mean()) <= 2.0  # 0.04 deg
    assert saturated_fraction(result) <= 0.05


def test_station_keeping_dives_nose_down_as_the_paper_flies_it():
    """Experiment D as the paper describes it: only the pitch is controlled, held at the mission file's nose-down
    pitch_deg (true pitch within 1.1 deg of it from 30 s on; measured 0.36 deg), and with its forward speed
    through the water the vehicle dives: the true depth never rises by more than 1 cm from 30 s on and ends
    8-72 m below its start (measured: 5 m to 28.9 m, 23.9 m, in 450 s).

    Planted and caught: station.toml back at pitch_deg = 0 (the depth stays within 4.99-5.05 m)."""
    data = tomllib.loads((PAPER / "station.toml").read_text())
    pitch = data["legs"][0]["vertical"]["pitch_deg"]
    start = data["start"]["position"][2]
    assert data["legs"][0]["vertical"]["mode"] == "pitch"
    result = run("station.toml")
    log = result.log
    late = log.t >= 30.0
    z, theta = np.asarray(log["z"]), np.degrees(np.asarray(log["theta"]))
    assert np.max(np.abs(theta[late] - pitch)) <= 1.1
    assert np.max(np.maximum.accumulate(z[late]) - z[late]) <= 0.01
    assert 8.0 <= z[-1] - start <= 72.0


def _proximity_after_first(result) -> float:
    """Fraction of the control ticks in proximity from the first one on (the last row is the final state)."""
    phase = result.log.labels("guidance_phase")[:-1]
    return float(np.mean(phase[np.argmax(phase == "proximity"):] == "proximity"))


def test_missions_survive_model_error():
    """Plant damping x1.3 and added mass x0.8 against the nominal controllers; every figure about 3x the measured.

    Catches a controller that quietly leans on the plant's true parameters (the figures would not move)
    or loses the manoeuvre under model error: each run's status and proximity are asserted, not only its
    accuracy. The circle is the honest exception: the paper's law loses proximity a fifth of the time and
    flies 4.3 of its 6 laps by max_time (the lap count is signed, so wandering in approach adds nothing).
    """
    vertical_run = run("vertical.toml", model_error=True)
    vertical = vertical_figures(vertical_run)
    assert vertical_run.status == "completed"
    assert vertical["overshoot"] <= 0.37 and vertical["depth_rms"] <= 0.005  # 0.124 m, 0.0016 m
    assert max(vertical["pitch_final_error"]) <= 0.17 and max(vertical["pitch_settle"]) <= 19.0  # 0.056 deg, 6.3 s
    line = run("line.toml", model_error=True)
    converged, rms, largest, _ = line_figures(line)
    assert line.status == "completed" and _proximity_after_first(line) == 1.0
    assert converged <= 400.0 and rms <= 0.0008 and largest <= 0.0083  # 133 s, 0.00026 m, 0.0028 m
    circle = run("circle.toml", model_error=True)
    rms, largest, in_proximity, depth_rms = circle_figures(circle)
    assert circle.status == "time_limit" and 3.5 <= circle_laps_flown(circle) < 6.0  # 4.33 laps
    assert in_proximity >= 0.7 and _proximity_after_first(circle) >= 0.7  # 0.793
    assert rms <= 6.7 and largest <= 16.0 and depth_rms <= 0.0005  # 2.22 m, 5.39 m, 0.00016 m
    station = run("station.toml", model_error=True)
    reached, distance, heading_error = station_figures(station)
    assert station.status == "completed" and _proximity_after_first(station) == 1.0
    assert reached <= 250.0 and abs(heading_error.mean()) <= 0.11  # 82.6 s, 0.037 deg
    assert np.sqrt(np.mean(distance ** 2)) <= 0.084 and np.percentile(distance, 95) <= 0.22  # 0.028, 0.075 m


def circle_laps_flown(result) -> float:
    leg = result.legs[0]
    log = result.log
    return signed_laps(log["x"][:-1], log["y"][:-1], leg.geometry["center"], leg.geometry["direction"])


def test_same_mission_same_log():
    first, second = run("circle.toml"), run("circle.toml")
    assert np.array_equal(first.log.data, second.log.data, equal_nan=True)
