"""The flights do what the mission file asks, judged on the mission file and the true state.

Every figure here is measured against an independent source: the TOML text of the mission (read with
tomllib, not through maresim's loader), the true position and attitude in the log, and geometry written
in the tests (tests/truth.py). None compares the log's references with themselves.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from golden import PAPER_POSITIONING, mission_key, shipped_missions, variant_mission
from maresim.mission.loading import mission_from_dict
from maresim.missions import PAPER_MISSIONS
from maresim.flight.mission_run import fly
from truth import signed_laps

SEEDS = (1, 2, 3)
#: The vertical modes whose leg sets a pitch (and, for depth, a depth) that the log must carry.
PITCH_MODES = ("heave", "depth", "pitch")


def _leg_rows(log, index: int) -> np.ndarray:
    """The control ticks of leg ``index`` (the last row is the final state, not a tick)."""
    rows = log["leg"] == index
    rows[-1] = False
    return rows


@pytest.mark.parametrize("path", shipped_missions(), ids=mission_key)
def test_logged_references_are_the_mission_files(path):
    """Per leg, z_ref is the file's depth and theta_ref the radians of its pitch_deg, on every tick.

    Catches references stored wrongly between the file and the loop: pitch with the wrong sign, depth
    offset (0.3 m too deep), degrees not converted.
    """
    text = tomllib.loads(path.read_text())
    legs, shared = text["legs"], text.get("defaults", {}).get("vertical", {})
    result = fly(variant_mission(path, "true_state"))
    log = result.log
    checked = 0
    for index, leg in enumerate(legs[:len(result.legs)]):
        vertical = leg.get("vertical")
        if vertical is not None and vertical["mode"] == "depth":  # [defaults] fill the keys a leg leaves out
            vertical = {**shared, **vertical}
        rows = _leg_rows(log, index)
        if vertical is None or vertical["mode"] not in PITCH_MODES or not rows.any():
            continue
        assert np.all(log["theta_ref"][rows] == math.radians(vertical.get("pitch_deg", 0.0))), leg["name"]
        if vertical["mode"] == "depth":
            assert np.all(log["z_ref"][rows] == vertical["depth"]), leg["name"]
        checked += 1
    assert checked >= 1 or all(leg.get("vertical", {}).get("mode") not in PITCH_MODES for leg in legs)


def test_experiment_a_steps_the_pitch_as_the_paper_does():
    """Fig. 14: pitch steps (0, 10), (10, -10), (-10, 10), (10, 0) deg at 1.5 m, and the true pitch gets there.

    Catches a pitch reference of the wrong sign (the true pitch would end at -10 deg where +10 is asked)
    and a depth held anywhere but the file's 1.5 m.
    """
    path = PAPER_MISSIONS / "vertical.toml"
    legs = tomllib.loads(path.read_text())["legs"]
    result = fly(variant_mission(path, "true_state"))
    log = result.log
    asked = [leg["vertical"].get("pitch_deg", 0.0) for leg in legs[1:]]  # after the dive
    assert list(zip(asked[:-1], asked[1:])) == [(0.0, 10.0), (10.0, -10.0), (-10.0, 10.0), (10.0, 0.0)]
    for index, pitch_deg in enumerate(asked, start=1):
        rows = np.flatnonzero(_leg_rows(log, index))
        settled = rows[-100:]  # the last second of the 30 s leg
        assert np.degrees(log["theta"][settled]) == pytest.approx(pitch_deg, abs=0.3)  # within 0.06 deg
        assert log["z"][settled] == pytest.approx(legs[index]["vertical"]["depth"], abs=0.03)  # within 0.007 m


@pytest.mark.parametrize("law", ["paper", "feedforward"])
@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_circles_are_flown_in_the_asked_direction(direction, law):
    """The true track turns about the centre in the asked direction for about until.laps laps.

    Catches circles flown the other way (laps come out near -6) and a lap count that ends the leg
    early or late.
    """
    path = PAPER_MISSIONS / "circle.toml"
    data = tomllib.loads(path.read_text())
    leg = data["legs"][0]
    leg["horizontal"].update(direction=direction, law=law)
    result = fly(mission_from_dict(data, source=str(path), base_dir=PAPER_MISSIONS))
    rows = _leg_rows(result.log, 0)
    laps = signed_laps(result.log["x"][rows], result.log["y"][rows], leg["horizontal"]["center"], direction)
    assert result.status == "completed"
    assert 0.95 * leg["until"]["laps"] <= laps <= leg["until"]["laps"] + 0.5


def _fly_line(seed: int | None):
    """line.toml on the true state (seed None) or on the paper's acoustic fixes with ``seed``."""
    data = tomllib.loads((PAPER_MISSIONS / "line.toml").read_text())
    if seed is not None:
        data["seed"], data["positioning"] = seed, dict(PAPER_POSITIONING)
    return data, fly(mission_from_dict(data, source="line.toml", base_dir=PAPER_MISSIONS))


def _true_cross_track(data: dict, log) -> np.ndarray:
    """Signed distance of the true position from the file's line (positive to the right of it)."""
    line = data["legs"][0]["horizontal"]
    (x1, y1), (x2, y2) = line["start"], line["end"]
    length = math.hypot(x2 - x1, y2 - y1)
    return ((log["y"] - y1) * (x2 - x1) - (log["x"] - x1) * (y2 - y1)) / length


@pytest.fixture(scope="module")
def line_runs():
    return {seed: _fly_line(seed) for seed in (None, *SEEDS)}


@pytest.mark.parametrize("seed", SEEDS)
def test_on_fixes_the_controllers_fly_the_estimate(line_runs, seed):
    """With [positioning] the path error the guidance used is not the true one: it is off by the
    estimation error, and the true tracking is far worse than on the true state.

    Catches controllers that read the true x, y instead of the estimate (the guidance's error would
    equal the true one, and the track would be as good as on the true state).
    Measured from 150 s on (seeds 1-3): guidance minus true error 0.20-0.39 m RMS; true cross-track RMS
    0.23-0.42 m on fixes against 0.0068 m on the true state (34-63 times).
    """
    data, flown = line_runs[seed]
    log = flown.log
    after = (log.t >= 150.0) & np.isfinite(log["cross_track"])  # on the line, in proximity
    after[-1] = False
    true_error = _true_cross_track(data, log)
    guidance_minus_truth = log["cross_track"][after] - true_error[after]
    assert np.sqrt(np.mean(guidance_minus_truth ** 2)) >= 0.07  # 0.20-0.36 m
    # the line runs north, so the estimate's error across it is its error in y
    assert guidance_minus_truth == pytest.approx(log["y_est"][after] - log["y"][after], abs=1e-9)
    truth_data, truth_flown = line_runs[None]
    truth_log = truth_flown.log
    truth_after = truth_log.t >= 150.0
    truth_after[-1] = False
    rms_on_fixes = np.sqrt(np.mean(true_error[after] ** 2))
    rms_on_truth = np.sqrt(np.mean(_true_cross_track(truth_data, truth_log)[truth_after] ** 2))
    assert rms_on_fixes >= 10.0 * rms_on_truth
