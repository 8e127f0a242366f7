"""The lookahead line-of-sight mode (guidance/los.py), added as one module and one registry line: it flies
its line from the mission file, judged on the true track with geometry written here."""

from __future__ import annotations

import math

import numpy as np
import pytest

import maresim

LINE_START, LINE_END = (0.0, 0.0), (150.0, 0.0)


def _mission(current_east: float, start_east: float, lookahead: float = 5.0) -> dict:
    return {
        "name": "los", "seed": 1, "max_time": 400.0,
        "start": {"position": [0.0, start_east, 5.0], "attitude_deg": [0.0, 0.0, 30.0]},
        "current": {"velocity": [0.0, current_east, 0.0]},
        "legs": [{"name": "los", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "los", "start": list(LINE_START), "end": list(LINE_END), "u": 1.0,
                                 "lookahead": lookahead},
                  "until": {"arrived": True}}],
    }


def _cross_track(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed distance to the right of the line from LINE_START to LINE_END (here: east of a north line)."""
    heading = math.atan2(LINE_END[1] - LINE_START[1], LINE_END[0] - LINE_START[0])
    return -(x - LINE_START[0]) * math.sin(heading) + (y - LINE_START[1]) * math.cos(heading)


@pytest.mark.parametrize("start_east", [-12.0, 12.0], ids=["west_of_the_line", "east_of_the_line"])
def test_los_converges_to_its_line_and_arrives(start_east):
    """From 12 m either side, in still water: on the line after 80 m along it, arrived at its end.

    Planted bug it catches: psi_d = psi_l + atan(e_d / Delta) (steering away from the line). Measured:
    1.0e-6 and 1.5e-6 m RMS after 80 m, arrival at x = 150.015 m."""
    result = maresim.fly(maresim.load_mission(_mission(0.0, start_east)))
    assert result.status == "completed"
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    error = _cross_track(x, y)
    assert abs(error[0] - start_east) < 1e-9
    after = x > 80.0
    assert np.sqrt(np.mean(error[after] ** 2)) < 5e-6
    assert x[-1] >= LINE_END[0] - 0.5


def test_los_in_a_cross_current_keeps_a_steady_offset_down_current():
    """In a current c = 0.2 m/s across the line, LOS (no integral action) settles with a steady offset down
    the current: holding the crab angle asin(c / u) needs atan(e_d / Delta) = that angle, so
    e_d = Delta c / sqrt(u^2 - c^2) = 1.0206207 m for Delta = 5 m, u = 1 m/s (the reason for integral LOS).
    Measured: every sample from x = 100 m to 140 m within 4e-8 m of it.

    Planted bug it catches: psi_d = psi_l + atan(e_d / Delta), as above (the vehicle leaves the line)."""
    result = maresim.fly(maresim.load_mission(_mission(0.2, 0.0)))
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    steady = _cross_track(x, y)[(x > 100.0) & (x < 140.0)]
    expected = 5.0 * 0.2 / math.sqrt(1.0 - 0.2 ** 2)
    assert np.all(steady > 0.0), "the offset must be down the current (east)"
    assert np.max(np.abs(steady - expected)) < 1e-7
