"""REMUS 100 station keeping (src/maresim/model/data/remus100.gains.toml, [goto_hold]): the figures its gains file
states, measured here on the true state at the depth the mission asks.

The configuration: missions/paper/station.toml flown by remus100 with its vertical part holding the start depth of
5 m (mode "depth"). The paper's pitch-only variant, as station.toml flies MARES, does not keep REMUS 100 there: it
is 7 N buoyant and nothing in the pitch-only loop answers the heave, so it floats up to the surface, where a hold
figure describes a surfaced vehicle (test_the_pitch_only_variant_does_not_keep_remus_at_depth)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from maresim.flight.mission_run import fly
from maresim import load_mission
from maresim.report.experiments import HOLD_AFTER, distance_to, time_to_proximity

STATION = Path(__file__).parents[1] / "missions" / "paper" / "station.toml"
DIRECTIONS = tuple(range(0, 360, 45))  # deg, the current's direction (towards, from north)


def remus_station(speed: float, direction_deg: float, vertical: dict | None = None):
    """paper/station flown by remus100 in a current of ``speed`` towards ``direction_deg``, holding 5 m."""
    data = tomllib.loads(STATION.read_text())
    depth = data["start"]["position"][2]
    data["vehicle"] = "remus100"
    data.pop("requirements")
    angle = math.radians(direction_deg)
    data["current"] = {"velocity": [speed * math.cos(angle), speed * math.sin(angle), 0.0]}
    data["legs"][0]["vertical"] = vertical or {"mode": "depth", "depth": depth}
    return fly(load_mission(data)), data


def hold(result, data) -> tuple[np.ndarray, np.ndarray]:
    """The TRUE distance to the mission's target and the true depth over the hold (from HOLD_AFTER after the first
    tick in proximity), computed from the log's x, y, z and the target of the mission dict."""
    log = result.log
    reached = time_to_proximity(result)
    assert math.isfinite(reached) and result.status == "completed"
    rows = log.t >= reached + HOLD_AFTER
    return distance_to(log, data["legs"][0]["horizontal"]["target"])[rows], np.asarray(log["z"])[rows]


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2)))


#: Per current speed (m/s): the measured hold RMS over the 8 directions (lowest, highest) and the largest distance,
#: on 2026-12-22; the gains file states them. The bounds below are about 3x (and a third of the lowest figure
#: where a low figure would itself contradict the claim).
MEASURED = {0.005: (0.024, 0.122, 0.145), 0.03: (0.012, 0.023, 0.125)}


@pytest.mark.parametrize("speed", [0.005, 0.03])
def test_remus_holds_at_its_depth_in_weak_currents_as_its_gains_file_says(speed):
    """At 0.005 m/s the weak-current law circles the target (measured hold RMS 0.024-0.122 m over the 8
    directions, 0.145 m at most), at 0.03 m/s 0.012-0.023 m RMS (0.125 m at most); the true depth stays within
    1.5 cm of the 5 m asked (measured 4.996-5.004 m at every speed).

    Planted and caught: the figures measured on the pitch-only variant (the depth leaves 5 m by metres); the
    weak-current circling of 0.005 m/s gone from the claim (the lower bound of its worst direction, 0.04 m)."""
    low, high, largest = MEASURED[speed]
    figures = []
    for direction in DIRECTIONS:
        distance, depth = hold(*remus_station(speed, direction))
        assert np.max(np.abs(depth - 5.0)) <= 0.015, direction
        figures.append((rms(distance), float(distance.max())))
    worst = max(value for value, _ in figures)
    assert worst <= 3.0 * high and max(peak for _, peak in figures) <= 3.0 * largest
    assert worst >= high / 3.0


def test_remus_at_0_2_m_s_holds_in_five_directions_and_swings_in_three():
    """At 0.2 m/s (the paper's law, eq. 63-64): in still water 0.0004 m RMS (bound 0.002); in the current, the
    directions 0, 45, 180, 225 and 270 deg hold 0.007-0.013 m RMS (bound 0.04 m), but 90, 135 and 315 deg swing
    (measured 0.30-0.55 m RMS, 1.02-1.88 m at most): at least 0.1 m RMS and at most 1.7 m RMS and 5.7 m there.
    The depth within 1.5 cm of 5 m throughout.

    Planted and caught: the gains file's old claim (0.003-0.014 m RMS at 0.2 m/s in every direction) as the
    bound of the swinging directions."""
    distance, depth = hold(*remus_station(0.0, 0.0))
    assert rms(distance) <= 0.002 and np.max(np.abs(depth - 5.0)) <= 0.015
    for direction in DIRECTIONS:
        distance, depth = hold(*remus_station(0.2, direction))
        assert np.max(np.abs(depth - 5.0)) <= 0.015, direction
        if direction in (90, 135, 315):
            assert 0.1 <= rms(distance) <= 1.7 and distance.max() <= 5.7, direction
        else:
            assert rms(distance) <= 0.04, direction


def test_the_pitch_only_variant_does_not_keep_remus_at_depth():
    """station.toml's own vertical part (pitch only) flown by REMUS 100 from 5 m at pitch 0: the vehicle floats up
    (7 N buoyant, no heave feedback) and is within 1 m of the surface by the end (measured 0.34 m in still
    water): the reason the figures above are measured with a depth hold.

    Planted and caught: net_buoyancy read with the wrong sign (it would sink)."""
    result, _ = remus_station(0.0, 0.0, vertical={"mode": "pitch", "pitch_deg": 0.0})
    z = np.asarray(result.log["z"])
    assert z[-1] <= 1.0 and z[-1] < z[0] - 4.0
