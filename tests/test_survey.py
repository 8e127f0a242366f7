"""Survey missions (issue 13): waypoints and rows legs with the paper, LOS and ILOS laws, the yo-yo profile,
the [defaults] table and the coverage figure. Every flight is judged on the true state against the rows
and bounds computed here from the mission's keys, never on the logged references."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import maresim
from maresim.errors import InputError

U, CURRENT, SPACING, LENGTH, COUNT = 0.8, 0.2, 20.0, 100.0, 4
#: The issue's four-row survey: rows north from the origin, stepping east (starboard), the current across them.
SURVEY = {
    "name": "survey", "seed": 1, "max_time": 900.0,
    "start": {"position": [0.0, 0.0, 10.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
    "current": {"velocity": [0.0, CURRENT, 0.0]},
    "defaults": {"horizontal": {"u": U, "law": "ilos"}, "vertical": {"depth": 10.0}},
    "legs": [{"name": "survey", "vertical": {"mode": "depth"},
              "horizontal": {"mode": "rows", "origin": [0.0, 0.0], "heading_deg": 0.0, "length": LENGTH,
                             "spacing": SPACING, "count": COUNT, "first_turn": "starboard"},
              "until": {"arrived": True}}],
}


def _mission(law: str = "ilos", current: float = CURRENT, fixes: bool = False) -> dict:
    data = copy.deepcopy(SURVEY)
    data["defaults"]["horizontal"]["law"] = law
    data["current"]["velocity"] = [0.0, current, 0.0]
    if fixes:
        data["positioning"] = {"rate_hz": 0.5, "sigma": 1.5}
    return data


def expected_rows() -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, end) of each row from the mission's keys: row k is k * spacing east of the first (starboard of
    north), flown north when k is even and south when odd."""
    rows = []
    for k in range(COUNT):
        west_end, north_end = np.array([0.0, k * SPACING]), np.array([LENGTH, k * SPACING])
        rows.append((west_end, north_end) if k % 2 == 0 else (north_end, west_end))
    return rows


def row_passes(log) -> list[dict]:
    """Per row, on the true track: the samples within spacing / 2 of it from 15 m along it to its end, their
    cross-track error (positive to the right), time span, and whether the along-track position grew; and
    ``entry``, the cross-track error over its first 15 m."""
    x, y, t = log["x"].to_numpy(), log["y"].to_numpy(), log["t"].to_numpy()
    passes = []
    for start, end in expected_rows():
        direction = (end - start) / np.linalg.norm(end - start)
        along = (x - start[0]) * direction[0] + (y - start[1]) * direction[1]
        cross = -(x - start[0]) * direction[1] + (y - start[1]) * direction[0]
        near = np.abs(cross) < SPACING / 2
        window = np.flatnonzero(near & (along >= 15.0) & (along <= LENGTH))
        passes.append({"window": window, "error": cross[window], "entry": cross[near & (along >= 0.0) & (along < 15.0)],
                       "t0": t[window[0]], "t1": t[window[-1]],
                       "contiguous": bool(np.all(np.diff(window) == 1)),
                       "forward": bool(np.all(np.diff(along[window]) > 0.0))})
    return passes


@pytest.fixture(scope="module")
def ilos_survey():
    return maresim.fly(maresim.load_mission(_mission()))


def test_rows_generate_the_boustrophedon_of_the_mission_keys():
    """The generated points: each row's start and end where the keys put them, the turn a half circle of
    diameter spacing beyond the row's end, stepping to starboard (port mirrors it).

    Planted bug it catches: the rows stepped to port for first_turn = "starboard" (across = left normal):
    row 1 at y = -20 instead of +20."""
    from maresim.guidance.rows import TURN_CHORDS, row_points

    points = np.array(row_points((0.0, 0.0), 0.0, LENGTH, SPACING, COUNT, "starboard"))
    assert len(points) == COUNT * 2 + (COUNT - 1) * (TURN_CHORDS - 1)
    for k, (start, end) in enumerate(expected_rows()):
        i = k * (TURN_CHORDS + 1)
        np.testing.assert_allclose(points[i], start, atol=1e-12)
        np.testing.assert_allclose(points[i + 1], end, atol=1e-12)
        if k + 1 < COUNT:
            centre = end + np.array([0.0, SPACING / 2])
            turn = points[i + 1:i + TURN_CHORDS + 2]
            np.testing.assert_allclose(np.hypot(*(turn - centre).T), SPACING / 2, atol=1e-12)
            beyond = (turn[:, 0] - end[0]) * (1.0 if k % 2 == 0 else -1.0)
            assert np.all(beyond >= -1e-12) and beyond.max() == pytest.approx(SPACING / 2)
    mirrored = np.array(row_points((0.0, 0.0), 0.0, LENGTH, SPACING, COUNT, "port"))
    np.testing.assert_allclose(mirrored, points * [1.0, -1.0], atol=1e-12)
    rotated = np.array(row_points((5.0, -3.0), 90.0, LENGTH, SPACING, 2, "starboard"))
    np.testing.assert_allclose(rotated[:2], [[5.0, -3.0], [5.0, 97.0]], atol=1e-9)  # east, then step south
    assert rotated[-1] == pytest.approx([5.0 - SPACING, -3.0])


def test_the_ilos_survey_in_a_cross_current_holds_every_row(ilos_survey):
    """The issue's survey, ILOS, 0.2 m/s across the rows, true state: every row flown once, in order and in its
    direction, cross-track RMS <= 0.1 m and max <= 0.5 m after its first 15 m (the issue's figures; measured
    RMS 0.050, 0.050, 0.051, 0.051 m, max 0.17, 0.28, 0.29, 0.29 m).

    Planted bugs it catches: the ILOS integral with its sign flipped (d(y_int)/dt = -Delta e / ...: the rows
    drift down the current, RMS > 1 m); rows generated to port (the passes are not found)."""
    assert ilos_survey.status == "completed"
    passes = row_passes(ilos_survey.log)
    for k, flown in enumerate(passes):
        error = flown["error"]
        assert flown["contiguous"] and flown["forward"], k
        assert np.sqrt(np.mean(error ** 2)) <= 0.1, k
        assert np.max(np.abs(error)) <= 0.5, k
    assert all(a["t1"] < b["t0"] for a, b in zip(passes[:-1], passes[1:]))


def test_the_ilos_integral_carried_through_a_turn_holds_the_next_row_from_its_start(ilos_survey):
    """The ILOS integral carried to the next segment through the current it stands for (waypoints._switch):
    on rows 1-3, entered after a turn with the current now on the other side, |e| over the first 15 m stays
    <= 0.8 m (measured max 0.51, 0.51, 0.52 m, RMS 0.33-0.34 m). The test above starts 15 m along each row,
    by which the integral has settled either way.

    Planted bug it catches: the integral restarted at every segment, as the paper law's is (no carry): max
    1.22 m over the first 15 m of rows 1-3 (RMS 0.77 m); from 15 m on the rows are as good as with it. The
    carried current put along the segment's left normal instead of its right (sign flipped): max 2.07 m."""
    for k, flown in enumerate(row_passes(ilos_survey.log)[1:], start=1):
        assert np.max(np.abs(flown["entry"])) <= 0.8, k


def test_the_summary_has_the_generated_points_and_the_coverage_of_the_true_track(ilos_survey):
    """summary: the rows' points (their starts and ends those of the keys) and the coverage, the fraction of
    the 100 m x 60 m rectangle within swath / 2 = 5 m of the true track, recomputed here by brute force on a
    2 m grid (measured 0.502 in the summary: each row covers 10 m of its 20 m spacing).

    Planted bug it catches: coverage counted within the whole swath (10 m) of the track: 1.0."""
    leg = ilos_survey.summary["legs"][0]
    points = np.array(leg["points"])
    for start, end in expected_rows():
        assert np.min(np.hypot(*(points - start).T)) < 1e-9 and np.min(np.hypot(*(points - end).T)) < 1e-9
    assert leg["swath"] == 10.0
    x, y = ilos_survey.log["x"].to_numpy()[::50], ilos_survey.log["y"].to_numpy()[::50]
    gx, gy = np.meshgrid(np.arange(1.0, LENGTH, 2.0), np.arange(1.0, SPACING * (COUNT - 1), 2.0))
    nearest = np.min(np.hypot(gx.ravel()[:, None] - x[None, :], gy.ravel()[:, None] - y[None, :]), axis=1)
    assert leg["coverage"] == pytest.approx(np.mean(nearest <= 5.0), abs=0.03)
    assert 0.45 < leg["coverage"] < 0.55


def test_the_survey_on_acoustic_fixes_stays_within_the_issue_figure():
    """On fixes (0.5 Hz, 1.5 m), true state: cross-track RMS of each row after 15 m <= 0.8 m (the issue's
    figure; measured 0.40, 0.16, 0.24, 0.17 m; max 1.21, 0.38, 0.45, 0.37 m).

    The guidance flies the estimate: the logged cross_track (the kernel's e_d) is the estimated position's
    distance to the row (to 1e-9 m) in at least 98 % of each row's samples (measured 98.9, 99.2, 99.7 and
    99.99 %; the others are ticks where a fix moves the logged estimate after the guidance has read it).

    Planted bugs it catches: the ILOS integral with its sign flipped (as above); the guidance fed the true
    position instead of the estimate (closed_loop: nav[0], nav[1] = state[0], state[1]): the rows pass with
    a smaller error (RMS 0.05 m), but e_d matches the estimate in none of the samples."""
    result = maresim.fly(maresim.load_mission(_mission(fixes=True)))
    assert result.status == "completed"
    log = result.log
    cross_track, x_est, y_est = (log[key].to_numpy() for key in ("cross_track", "x_est", "y_est"))
    for k, (flown, (start, end)) in enumerate(zip(row_passes(log), expected_rows())):
        assert flown["forward"] and np.sqrt(np.mean(flown["error"] ** 2)) <= 0.8, k
        direction = (end - start) / np.linalg.norm(end - start)
        window = flown["window"]
        estimated = -(x_est[window] - start[0]) * direction[1] + (y_est[window] - start[1]) * direction[0]
        assert np.mean(np.abs(cross_track[window] - estimated) < 1e-9) >= 0.98, k


def test_los_rows_keep_the_closed_form_offset_down_the_current():
    """LOS has no integral: across a current c each row settles at e = Delta c / sqrt(u^2 - c^2) = 1.0328 m down
    the current (u = 0.8 m/s), east of the northbound rows and of the southbound ones alike. With los.lookahead
    overridden to 6 m (ilos.lookahead stays 4 m): e = 1.5492 m, measured within 3.0e-4 m of it over 40-90 m
    of every row (bound 1e-3 m).

    Planted bug it catches: the los law reading ilos.lookahead (e = 1.0328 m)."""
    data = _mission(law="los")
    data["gains"] = {"los": {"lookahead": 6.0}}
    result = maresim.fly(maresim.load_mission(data))
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    expected = 6.0 * CURRENT / math.sqrt(U ** 2 - CURRENT ** 2)
    for k, (start, end) in enumerate(expected_rows()):
        north = 1.0 if end[0] > start[0] else -1.0
        middle = (np.abs(y - start[1]) < SPACING / 2) & ((x - start[0]) * north > 40.0) & ((x - start[0]) * north < 90.0)
        east = y[middle] - start[1]
        assert np.max(np.abs(east - expected)) < 1e-3, k


def test_the_paper_law_flies_each_segment_with_its_line_law():
    """law = "paper" on a waypoints leg with a right-angle turn in a cross current: after the turn it holds the
    second segment (the line law of eq. 39-50 with its integral; measured RMS 2.4e-4 m) and arrives at its end.

    Planted bug it catches: the law codes shifted in the leg table (paper flown as ilos: RMS above 1e-3 m)."""
    data = {"name": "wp", "seed": 1, "max_time": 400.0,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
            "current": {"velocity": [0.0, CURRENT, 0.0]},
            "legs": [{"name": "wp", "vertical": {"mode": "depth", "depth": 5.0},
                      "horizontal": {"mode": "waypoints", "points": [[0.0, 0.0], [60.0, 0.0], [60.0, -80.0]],
                                     "u": U, "law": "paper"},
                      "until": {"arrived": True}}]}
    result = maresim.fly(maresim.load_mission(data))
    assert result.status == "completed" and result.summary["legs"][0]["end_condition_met"]
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    second = y < -30.0
    assert np.sqrt(np.mean((x[second] - 60.0) ** 2)) < PAPER_BOUND
    assert y[-1] <= -80.0 + 0.5 and abs(x[-1] - 60.0) < 0.5


PAPER_BOUND = 7.5e-4


@pytest.mark.parametrize("law, held", [("paper", 0.03), ("los", 0.01), ("ilos", 0.37)])
def test_a_right_angle_turn_begins_at_its_wheel_over_point(law, held):
    """A 90 deg turn at u = 0.8 m/s in still water: the switch R tan(45 deg) = 3.2 m before the corner keeps the
    overshoot beyond the second segment to 1.43-1.45 m (all three laws; bound 3 m) and the second segment is
    held from 30 m along it (measured max 0.0095 m paper, 0.0034 m los, 0.12 m ilos: its integral keeps some
    of the turn; bounds about 3x).

    Planted bug it catches: the wheel-over distance left out (switching at the corner): 4.62 m overshoot."""
    data = {"name": "corner", "seed": 1, "max_time": 400.0,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
            "legs": [{"name": "corner", "vertical": {"mode": "depth", "depth": 5.0},
                      "horizontal": {"mode": "waypoints", "points": [[0.0, 0.0], [60.0, 0.0], [60.0, -80.0]],
                                     "u": U, "law": law},
                      "until": {"arrived": True}}]}
    result = maresim.fly(maresim.load_mission(data))
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    assert np.max(x - 60.0) <= 3.0
    assert np.max(np.abs(x[y < -30.0] - 60.0)) <= held


YOYO = {"name": "yoyo", "seed": 1, "max_time": 400.0,
        "start": {"position": [0.0, 60.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
        "legs": [{"name": "profile",
                  "vertical": {"mode": "yoyo", "depth_min": 5.0, "depth_max": 20.0, "pitch_deg": 20.0},
                  "horizontal": {"mode": "line", "start": [0.0, 60.0], "end": [200.0, 60.0], "u": U},
                  "until": {"arrived": True}}]}


def test_the_yoyo_stays_within_its_bounds_at_its_pitch():
    """The issue's profile (5-20 m at 20 deg), true state: the depth within the bounds +- 0.3 m (measured 5.01
    to 19.99 m); it turns at each bound (two dives and two climbs within 200 m); from 5 s after each turn
    (the true depth's extreme) until within REVERSAL_DEPTH of the next bound, |pitch| within 2 deg of 20 deg
    with the sign of the motion (measured 0.62 deg on every climb and dive).

    Planted bug it catches: the dive switching to the climb at depth_min instead of depth_max (the first dive
    reverses at once and the vehicle climbs out of the bounds)."""
    result = maresim.fly(maresim.load_mission(YOYO))
    assert result.status == "completed"
    log = result.log
    t, z, theta = log["t"].to_numpy(), log["z"].to_numpy(), np.degrees(log["theta"].to_numpy())
    assert z.min() >= 5.0 - 0.3 and z.max() <= 20.0 + 0.3
    going = np.sign(np.diff(z))
    turns = np.flatnonzero(np.diff(going) != 0) + 1
    assert len(turns) >= 3
    assert [round(z[i]) for i in turns[:3]] == [20, 5, 20]
    edges = list(turns) + [len(t) - 1]
    for a, b in zip(edges[:-1], edges[1:]):
        diving = z[b] > z[a]
        before_next = (20.0 - z > REVERSAL_DEPTH) if diving else (z - 5.0 > REVERSAL_DEPTH)
        window = (t >= t[a] + 5.0) & (t <= t[b]) & before_next
        signed = -theta[window] if diving else theta[window]
        assert np.max(np.abs(signed - 20.0)) <= YOYO_PITCH_BOUND, (t[a], diving)


YOYO_PITCH_BOUND = 2.0
#: The pitch reversal begins about u (1 - cos 20 deg) / max_q_ref + u sin(20 deg) / k_e = 0.46 m before a bound
#: (control/yoyo.py); a climb or dive is judged until the vehicle is within this of the bound it heads for.
REVERSAL_DEPTH = 0.6


#: How far a yo-yo's turn may end from its bound, past it or short of it (m): measured 0.008-0.020 m short of it
#: (tests below); the docs (docs/missions.md, yoyo) state it. About 3x.
YOYO_TURN_MARGIN = 0.06


@pytest.mark.parametrize("pitch, u, current", [(20.0, 0.8, None), (10.0, 0.8, None), (30.0, 0.8, None),
                                               (20.0, 1.2, None), (15.0, 0.8, [0.0, 0.2, 0.0]),
                                               (15.0, 0.5, [0.2, 0.3, 0.0])])
def test_the_yoyo_turns_end_at_the_bounds(pitch, u, current):
    """Every turn of the true depth (a local extreme) lies within YOYO_TURN_MARGIN of the bound it turns at, the
    bounds from the mission's keys: the reversal predicted from the vehicle's pitch, surge, heave and the lag of
    its pitch-rate loop ends at the bound (measured 0.008-0.020 m short of it in every case here; without the
    lag term, 0.057-0.19 m past it).

    Planted and caught: the pitch-rate loop's lag left out of control/yoyo.py's reversal_depth (0.06-0.19 m
    past the bound: caught in 5 of the 6 cases; at 10 deg it ends 0.057 m past, inside the margin)."""
    data = copy.deepcopy(YOYO)
    data["start"]["velocity"] = [u, 0.0, 0.0]
    data["legs"][0]["horizontal"]["u"] = u
    data["legs"][0]["vertical"]["pitch_deg"] = pitch
    if current is not None:
        data["current"] = {"velocity": current}
    shallow, deep = data["legs"][0]["vertical"]["depth_min"], data["legs"][0]["vertical"]["depth_max"]
    result = maresim.fly(maresim.load_mission(data))
    z = result.log["z"].to_numpy()
    going = np.sign(np.diff(z))
    turns = z[np.flatnonzero(np.diff(going) != 0) + 1]
    assert len(turns) >= 2
    for depth in turns:
        bound = deep if depth > 0.5 * (shallow + deep) else shallow
        assert abs(depth - bound) <= YOYO_TURN_MARGIN, (depth, bound)


@pytest.mark.parametrize("change, message", [
    (lambda leg: leg["horizontal"].update(count=14_287),
     "legs[0].horizontal.count = 14,287: at most 14,286 rows (two points each and 5 in each turn, at most 100,000 "
     "points in a leg"),
    (lambda leg: leg["horizontal"].update(spacing=5.0),
     "legs[0].horizontal.spacing = 5.0: must be at least 6.4 m (the turn between rows is a half circle of "
     "diameter spacing; its radius must be at least u / heading.max_r_ref = 3.2 m at u = 0.8 m/s: the vehicle's "
     "turning ability)"),
    (lambda leg: leg["horizontal"].update(law="pid"),
     "legs[0].horizontal.law = 'pid': must be one of 'paper', 'los' or 'ilos'"),
    (lambda leg: leg.update(horizontal={"mode": "waypoints", "points": [[float(i), 0.0] for i in range(100_001)]}),
     "legs[0].horizontal.points: 100,001 points; a path has 2 to 100,000 (maresim.guidance.waypoints.MAX_POINTS"),
    (lambda leg: leg.update(horizontal={"mode": "waypoints", "points": [[0.0, 0.0], [50.0, 0.0], [50.0, 3.0]]}),
     "legs[0].horizontal.points[2] = [50.0, 3.0]: the segment from legs[0].horizontal.points[1] is 3 m long; its "
     "turns need 3.2 m"),
    (lambda leg: leg.update(horizontal={"mode": "waypoints", "points": [[0.0, 0.0], [50.0, 0.0], [0.0, 20.0]]}),
     "legs[0].horizontal.points[1] = [50.0, 0.0]: the path turns 158.2 deg there; at most 150 deg"),
    (lambda leg: leg.update(vertical={"mode": "yoyo", "depth_min": 20.0, "depth_max": 5.0, "pitch_deg": 20.0}),
     "legs[0].vertical.depth_max = 5.0: must be deeper than depth_min = 20.0 m"),
    (lambda leg: leg.update(vertical={"mode": "yoyo", "depth_min": 2.0, "depth_max": 5.0, "pitch_deg": 75.0}),
     "legs[0].vertical.pitch_deg = 75.0: must be in (0, 60] deg"),
])
def test_bad_survey_keys_are_refused_naming_the_leg_and_key(change, message):
    """Each bad value is refused with its leg, key, value and the allowed range (compared by their start).
    Planted and caught: the rows limit left unchecked (14,287 rows refused only as 100,002 generated points,
    naming neither the count nor its range)."""
    data = copy.deepcopy(SURVEY)
    change(data["legs"][0])
    with pytest.raises(InputError) as caught:
        maresim.load_mission(data)
    assert any(problem.startswith(message) for problem in caught.value.problems), caught.value.problems


def test_defaults_fill_the_legs_and_a_leg_overrides_them():
    """[defaults] gives u, law and depth to the legs whose mode has them; a leg's own value wins; the mission as
    flown holds the merged values. Planted bug it catches: the defaults winning over the leg's own value."""
    data = copy.deepcopy(SURVEY)
    data["legs"].append({"name": "own", "vertical": {"mode": "depth", "depth": 3.0},
                         "horizontal": {"mode": "waypoints", "points": [[0.0, 0.0], [10.0, 0.0]], "law": "paper",
                                        "u": 0.5}, "until": {"arrived": True}})
    legs = maresim.load_mission(data).mission.legs
    assert (legs[0].horizontal.u, legs[0].horizontal.law, legs[0].vertical.depth) == (U, "ilos", 10.0)
    assert (legs[1].horizontal.u, legs[1].horizontal.law, legs[1].vertical.depth) == (0.5, "paper", 3.0)


@pytest.mark.parametrize("defaults, message", [
    ({"horizontal": {"speed": 0.8}}, "defaults.horizontal.speed: no horizontal mode has this key (allowed: "),
    ({"horizontal": {"mode": "line"}}, "defaults.horizontal.mode: a mode cannot be a default"),
    ({"horizontal": {"u": 9.0}}, "legs[0].horizontal.u = 9.0: must be in (0, 1.46] m/s"),
])
def test_bad_defaults_are_refused_naming_the_key(defaults, message):
    """A default no mode has, a default mode, and a defaulted value out of range (named at the leg, with the
    defaults key it came from)."""
    data = copy.deepcopy(SURVEY)
    data["defaults"]["horizontal"] = defaults["horizontal"]
    with pytest.raises(InputError) as caught:
        maresim.load_mission(data)
    assert any(problem.startswith(message) for problem in caught.value.problems), caught.value.problems
    if message.startswith("legs[0]"):
        assert any("(the value of defaults.horizontal.u)" in problem for problem in caught.value.problems)


def test_the_plan_view_draws_the_generated_points(ilos_survey):
    """The plan view draws the rows' points (east right, north up). Planted bug: points drawn as (x, y)."""
    from maresim.report.mission_figures import plan_figure

    figure = plan_figure(ilos_survey.run.log, ilos_survey.run.legs, current=(0.0, CURRENT, 0.0), title="survey")
    drawn = [np.column_stack(line.get_data()) for line in figure.axes[0].lines]
    points = np.array(ilos_survey.summary["legs"][0]["points"])[:, ::-1]
    assert any(line.shape == points.shape and np.allclose(line, points) for line in drawn)


def test_the_shipped_survey_example_flies_to_its_end():
    """missions/survey.toml (rows, a waypoint transit and a yo-yo): every leg ends by its own condition, the
    rows' summary has its coverage, and the yo-yo stays within its bounds + 0.3 m on the true depth."""
    from maresim.missions import FOLDER

    result = maresim.fly(maresim.load_mission(FOLDER / "survey.toml"))
    legs = result.summary["legs"]
    assert result.status == "completed" and [leg["name"] for leg in legs] == ["survey", "transit", "profile"]
    assert all(leg["end_condition_met"] for leg in legs)
    assert 0.45 < legs[0]["coverage"] < 0.55
    log = result.log
    profile = log["leg"].to_numpy() == 2
    z = log["z"].to_numpy()[profile]
    assert z.max() <= 20.3 and z[np.argmax(z):].min() >= 4.7


#: A waypoints leg starting away from its first point: beside the middle of its first segment, 30 m west of it and
#: 50 m from p0, heading north (along the segment).
AWAY = {"name": "away", "seed": 1, "max_time": 600.0,
        "start": {"position": [40.0, -30.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [U, 0.0, 0.0]},
        "legs": [{"name": "path", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "waypoints", "points": [[0.0, 0.0], [80.0, 0.0], [80.0, 60.0]], "u": U},
                  "until": {"arrived": True}}]}


@pytest.mark.parametrize("law", ["paper", "los", "ilos"])
def test_a_leg_that_starts_away_from_its_first_point_flies_to_it_first(law):
    """join = "first_point" (the default): from 50 m away, beside the first segment, the true track passes within
    P0_BOUND of p0 (the mission's first point), and arrives at the end of the path; with join = "first_segment"
    it joins p0 -> p1 ahead of it and never comes within 5 m of p0 (the old rule, kept as an option).

    Planted and caught: the first tick's stage test inverted (far starts join the segment at once: 45-49 m
    from p0 at best)."""
    closest = {}
    for join in ("first_point", "first_segment"):
        data = copy.deepcopy(AWAY)
        data["legs"][0]["horizontal"].update(law=law, join=join)
        result = maresim.fly(maresim.load_mission(data))
        assert result.status == "completed" and result.summary["legs"][0]["end_condition_met"]
        x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
        closest[join] = float(np.min(np.hypot(x - 0.0, y - 0.0)))
        assert x[-1] >= 80.0 - 0.5 and y[-1] >= 60.0 - 0.5
    assert closest["first_point"] <= P0_BOUND[law], closest
    assert closest["first_segment"] > 5.0, closest


#: The closest true approach to p0 with join = "first_point", in still water (measured 0.0034 m paper, 0.0005 m los,
#: 0.038 m ilos; with first_segment 45-49 m), and for the rows survey in its 0.2 m/s cross current with ilos
#: (measured 0.21 m; paper 0.04 m, los 0.55 m: its steady offset in a current). Bounds about 3x, per law.
P0_BOUND = {"paper": 0.01, "los": 0.0015, "ilos": 0.12}
ROWS_ORIGIN_BOUND = 0.65


def test_a_rows_survey_that_starts_away_from_its_origin_flies_to_it_first():
    """The issue's survey (ilos, 0.2 m/s current) started 30 m west and 20 m south of the origin: the true track
    passes within ROWS_ORIGIN_BOUND of the first row's start (the origin of the mission's keys).

    Planted and caught: the first tick's stage test inverted (2.5 m from the origin at best)."""
    data = _mission()
    data["start"]["position"] = [-20.0, -30.0, 10.0]
    result = maresim.fly(maresim.load_mission(data))
    x, y = result.log["x"].to_numpy(), result.log["y"].to_numpy()
    assert result.status == "completed"
    assert float(np.min(np.hypot(x, y))) <= ROWS_ORIGIN_BOUND
