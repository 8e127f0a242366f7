"""Variable-length legs (issue 20): a path's points live in the mission's leg data table, where each leg's row
points (DATA_ADDRESS, DATA_SIZE), so a waypoints leg of 10,000 points and a survey of 200 rows validate and fly.
Every check is on the true state against the points and rows computed here from the mission's keys."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

import maresim
from maresim.control.leg_blocks import LegRow
from maresim.flight.mission_run import leg_tables
from maresim.guidance import waypoints as W
from maresim.guidance.rows import TURN_CHORDS
from maresim.sim import closed_loop as C

U = 1.0
#: A short path flown first, so that the long leg's points start past another leg's in the leg data table;
#: within the spiral's innermost arm (radius 20 m), so that no track crosses another leg's points.
SHORT = [[-10.0, -5.0], [5.0, -5.0], [5.0, 5.0]]


def spiral(count: int, spacing: float = 0.5, r0: float = 20.0, pitch: float = 30.0) -> list[list[float]]:
    """``count`` points ``spacing`` m apart along the Archimedean spiral r = r0 + pitch theta / (2 pi) about the
    origin (its arms ``pitch`` m apart, so that each point has one pass of the track near it)."""
    b, theta, points = pitch / (2.0 * math.pi), 0.0, []
    for _ in range(count):
        r = r0 + b * theta
        points.append([r * math.cos(theta), r * math.sin(theta)])
        theta += spacing / math.hypot(r, b)
    return points


def _two_legs(second: dict, max_time: float) -> dict:
    return {"name": "long-leg", "seed": 1, "max_time": max_time, "log": {"rate_hz": 10.0},
            "start": {"position": [-15.0, -5.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
            "defaults": {"vertical": {"depth": 5.0}, "horizontal": {"u": U}},
            "legs": [{"name": "short", "vertical": {"mode": "depth"},
                      "horizontal": {"mode": "waypoints", "points": SHORT}, "until": {"arrived": True}},
                     {"name": "long", "vertical": {"mode": "depth"}, "horizontal": second,
                      "until": {"arrived": True}}]}


#: Past the first JOIN_POINTS points of the spiral (the join from the short leg's end, 16 m off, overshoots by
#: up to 3.6 m over its first 9 m), every point has the true track within POINT_DISTANCE of it (measured at
#: most 0.33 m, on the innermost arm), besides the corner it cuts at a turn (corner_cut); each leg ends within
#: END_DISTANCE of its last point (measured 0.12 m and 0.04 m).
JOIN_POINTS, POINT_DISTANCE, END_DISTANCE = 30, 1.0, 0.4


def corner_cut(path, radius: float) -> np.ndarray:
    """At each point, how far from it a turn flown on a circle of ``radius`` tangent to both segments passes:
    radius (1 / cos(dchi / 2) - 1), dchi the path's change of course there (0 at the ends)."""
    path = np.asarray(path, dtype=float)
    course = np.arctan2(*np.diff(path, axis=0)[:, ::-1].T)
    turn = np.abs(np.remainder(np.diff(course) + np.pi, 2.0 * np.pi) - np.pi)
    return np.concatenate([[0.0], radius * (1.0 / np.cos(0.5 * turn) - 1.0), [0.0]])


def _closest_approaches(x, y, t, points) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the distance of the true track's closest sample and its time."""
    distances, nearest = cKDTree(np.column_stack([x, y])).query(np.asarray(points, dtype=float))
    return distances, t[nearest]


def test_a_10000_point_waypoints_leg_flies_through_its_points_in_order():
    """A 10,000-point spiral (0.5 m apart, 5 km) after a 3-point leg: the true track passes within POINT_DISTANCE
    (and the corner it cuts) of every point of both legs past the spiral's join, in the order given (the times
    of closest approach increase point by point), and each leg ends at its last point.

    Planted bugs it catches: the address off by one leg (leg_tables counting a leg's address after adding its
    own part: the short leg flies the spiral's first points, the spiral reads past the table, and the run does
    not complete), and off by one point (``_point`` reading from DATA_ADDRESS + 2: the short leg runs on to the
    spiral's first point, 4.2 m from its own last)."""
    points = spiral(10_000)
    loaded = maresim.load_mission(_two_legs({"mode": "waypoints", "points": points}, 8_000.0))
    result = maresim.fly(loaded)
    assert result.status == "completed"
    radius = U / loaded.gains.heading.max_r_ref
    x, y, t = (result.log[key].to_numpy() for key in ("x", "y", "t"))
    for leg, path, skip in zip(result.legs, (SHORT, points), (0, JOIN_POINTS)):
        distances, times = _closest_approaches(x, y, t, path[skip:])
        allowed = POINT_DISTANCE + corner_cut(path, radius)[skip:]
        assert np.all(distances <= allowed), (leg.name, int(np.argmax(distances - allowed)) + skip, distances.max())
        assert np.all(np.diff(times) > 0.0), (leg.name, np.flatnonzero(np.diff(times) <= 0.0)[:5] + skip)
        end = int(np.searchsorted(t, leg.end_time))
        assert math.dist((x[end], y[end]), path[-1]) <= END_DISTANCE, (leg.name, x[end], y[end])


ROWS, LENGTH, SPACING = 200, 40.0, 10.0
RIGHT_AFTER_SWITCH = 2.2  # m: the switch onto row k comes R tan 15 deg = 1.07 m before its start; measured 0.74 m


def _row_start(k: int) -> np.ndarray:
    """Where row k of the survey below begins, from its keys: rows north from the origin, stepping east."""
    return np.array([LENGTH if k % 2 else 0.0, k * SPACING])


def _survey(max_time: float) -> dict:
    return _two_legs({"mode": "rows", "origin": [0.0, 0.0], "heading_deg": 0.0, "length": LENGTH,
                      "spacing": SPACING, "count": ROWS, "first_turn": "starboard"}, max_time)


def test_a_200_row_survey_packs_every_row_after_the_first_leg():
    """The leg data of a 200-row survey flown after a 3-point leg: the first leg's part is its points, and at
    the survey's (DATA_ADDRESS, DATA_SIZE) each row's first and last points are its start and end from the keys,
    2 + TURN_CHORDS - 1 points apart, all 200 of them. Planted bug it catches: the address off by one leg."""
    loaded = maresim.load_mission(_survey(100.0))
    table, data = leg_tables(loaded.mission.legs)
    first, survey = table
    assert data[int(first[LegRow.DATA_ADDRESS]):][:int(first[LegRow.DATA_SIZE])].tolist() == np.ravel(SHORT).tolist()
    points = data[int(survey[LegRow.DATA_ADDRESS]):][:int(survey[LegRow.DATA_SIZE])].reshape(-1, 2)
    assert len(points) == 2 * ROWS + (TURN_CHORDS - 1) * (ROWS - 1)
    for k in range(ROWS):
        start, end = _row_start(k), _row_start(k) + (LENGTH if k % 2 == 0 else -LENGTH) * np.array([1.0, 0.0])
        np.testing.assert_allclose(points[k * (TURN_CHORDS + 1)], start, atol=1e-9, err_msg=f"row {k}")
        np.testing.assert_allclose(points[k * (TURN_CHORDS + 1) + 1], end, atol=1e-9, err_msg=f"row {k}")


def test_a_200_row_survey_flies_its_first_rows_switching_where_they_start():
    """A 200-row survey after a 3-point leg, flown 320 s tick by tick: the guidance's segment passes to row k's
    (k = 1 .. 4: segment k (TURN_CHORDS + 1)) when the true position is within RIGHT_AFTER_SWITCH of row k's start
    from the keys. Planted bug it catches: the address one point off (``_point`` reading DATA_ADDRESS + 2: the
    guidance flies each segment's successor, and row 4 is not reached in the 320 s)."""
    simulation = maresim.Simulation(maresim.load_mission(_survey(320.0)))
    switched = {}
    while not simulation.done:
        simulation.step()
        segment = int(simulation._run[C.Run.MEMORY + W.WaypointsMemory.SEGMENT])
        if simulation.leg == 1 and segment % (TURN_CHORDS + 1) == 0 and segment // (TURN_CHORDS + 1) not in switched:
            state = simulation.state
            switched[segment // (TURN_CHORDS + 1)] = np.array([state.x, state.y])
    assert {1, 2, 3, 4} <= set(switched), sorted(switched)
    for k in (1, 2, 3, 4):
        assert np.linalg.norm(switched[k] - _row_start(k)) <= RIGHT_AFTER_SWITCH, (k, switched[k])
