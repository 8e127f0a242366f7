"""The per-leg figures accumulated chunk by chunk (maresim.report.metrics.LegFiguresAccumulator) equal the
whole-log reference computation (tests/reference_metrics.py) for any chunking: on every shipped mission,
on test missions with positioning, faults and an abort, and on a synthetic log made to be hard.

Equality is to 1e-12 (|a - b| <= 1e-12 max(1, |b|)) for floats, exact for everything else. Each test
names the bug it was seen to catch when planted in a scratch copy of metrics.py.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import reference_metrics as reference
from golden import variant_mission
from maresim.flight.mission_run import fly
from maresim.mission.loading import load_mission, mission_from_dict
from maresim.missions import DEFAULT_MISSION, PAPER_MISSIONS
from maresim.report import metrics
from maresim.report.metrics import LegFiguresAccumulator, leg_metrics, mission_summary
from maresim.sim.legs import LegInfo
from maresim.sim.log import TickLog
from synthetic import tick_log

MAX_FORCE = np.full(4, 21.5)
FIXTURES = Path(__file__).parent / "fixtures" / "missions"
SHIPPED = sorted(DEFAULT_MISSION.parent.glob("*.toml")) + sorted(PAPER_MISSIONS.glob("*.toml"))


def _abort_mission():
    """The paper line on acoustic fixes, aborted by a thruster fault at 200 s (tests/test_positioning.py)."""
    data = tomllib.loads((PAPER_MISSIONS / "line.toml").read_text())
    data.update(seed=1, positioning={"rate_hz": 0.5, "sigma": 1.5}, safety={"on_fault": "abort"},
                faults=[{"kind": "thruster", "time": 200.0, "thruster": "port", "efficiency": 0.0}])
    return mission_from_dict(data, source="abort", base_dir=PAPER_MISSIONS)


#: name -> a function giving the LoadedMission: the shipped ones, the shipped goto, circle and rows on
#: acoustic fixes, the fixtures (faults, a tour cut by max_time) and an abort.
MISSIONS = {
    **{path.relative_to(DEFAULT_MISSION.parent).as_posix(): (lambda path=path: load_mission(path))
       for path in SHIPPED},
    **{f"{name} on fixes": (lambda path=path: variant_mission(path, "fixes_seed2"))
       for name, path in (("station", PAPER_MISSIONS / "station.toml"), ("circle", PAPER_MISSIONS / "circle.toml"),
                          ("survey", DEFAULT_MISSION.parent / "survey.toml"))},
    **{path.name: (lambda path=path: load_mission(path)) for path in sorted(FIXTURES.glob("*.toml"))},
    "abort": _abort_mission,
}


@pytest.fixture(scope="module")
def flights():
    return {name: fly(make()) for name, make in MISSIONS.items()}


def chunked(log: TickLog, bounds) -> list[TickLog]:
    bounds = np.unique(np.concatenate(([0, len(log)], np.asarray(bounds, dtype=int))))
    return [TickLog(log.columns, log.data[a:b], log.categories) for a, b in zip(bounds[:-1], bounds[1:])]


def streamed(log: TickLog, legs, max_force, bounds, max_rows=None) -> list[dict]:
    static = [dataclasses.replace(leg, start_time=math.nan, end_time=math.nan) for leg in legs]
    accumulator = LegFiguresAccumulator(static, max_force, max_rows=len(log) if max_rows is None else max_rows)
    for chunk in chunked(log, bounds):
        accumulator.add(chunk)
    return accumulator.figures(legs)


def expected(log: TickLog, legs, max_force) -> list[dict]:
    return [reference.to_json_ready(reference.leg_metrics(log, leg, max_force)) for leg in legs]


def difference(got, want, where="") -> float:
    """The largest relative difference of the floats of ``got`` and ``want``; asserts the rest equal."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and list(got) == list(want), (where, set(got) ^ set(want))
        return max([difference(got[key], want[key], f"{where}.{key}") for key in want], default=0.0)
    if isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        return max([difference(a, b, where) for a, b in zip(got, want)], default=0.0)
    if type(want) is float:
        assert type(got) is float, (where, got, want)
        return abs(got - want) / max(1.0, abs(want))
    assert type(got) is type(want) and got == want, (where, got, want)
    return 0.0


def assert_same(got, want, where=""):
    assert difference(got, want, where) <= 1e-12, where


def boundaries(log: TickLog, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Chunkings: whole, fixed sizes, at every leg change and one row either side, random."""
    n = len(log)
    changes = np.flatnonzero(np.diff(log["leg"])) + 1
    return {
        "whole": np.array([], dtype=int),
        "6000": np.arange(0, n, 6000),
        "997": np.arange(0, n, 997),
        "leg changes": np.concatenate((changes - 1, changes, changes + 1)),
        "random": rng.integers(0, n, 400),
        "random coarse": rng.integers(0, n, 7),
    }


@pytest.mark.parametrize("name", list(MISSIONS))
def test_chunked_figures_equal_the_whole_log_ones_on_flown_missions(flights, name):
    """Caught, planted one at a time: the after-convergence RMS sum reset at every chunk; the settle
    candidate not carried across chunks (taken as the chunk's first sample); hold_p95 over the last
    chunk only; the circle's proximity fraction counting the rows before the first proximity tick; the
    coverage thinning's phase restarted at every chunk; a chunk's rows all given to its first row's leg."""
    result = flights[name]
    want = expected(result.log, result.legs, result.max_force)
    rng = np.random.default_rng(sum(map(ord, name)))
    for chunking, bounds in boundaries(result.log, rng).items():
        assert_same(streamed(result.log, result.legs, result.max_force, bounds), want, f"{name}, {chunking}")


@pytest.mark.parametrize("name", list(MISSIONS))
def test_a_legs_first_row_is_at_its_start_time(flights, name):
    """The settling windows take the leg's first row as its start: the loop's LegInfo.start_time."""
    result = flights[name]
    leg = result.log["leg"]
    for info in result.legs:
        rows = np.flatnonzero(leg == info.index)
        assert rows.size and rows[-1] - rows[0] + 1 == rows.size  # one contiguous block
        assert result.log.t[rows[0]] == info.start_time


def test_every_shipped_mission_is_flown():
    assert {"default.toml", "survey.toml", "paper/circle.toml", "paper/line.toml", "paper/station.toml",
            "paper/vertical.toml"} <= set(MISSIONS)


def test_the_flights_exercise_every_kind_of_leg(flights):
    statuses = {result.status for result in flights.values()}
    modes = {leg.horizontal_mode for result in flights.values() for leg in result.legs}
    estimated = [name for name, result in flights.items() if np.isfinite(result.log["x_est"]).any()]
    assert {"completed", "aborted", "time_limit"} <= statuses
    assert {"line", "circle", "goto", "rows", "waypoints"} <= modes
    assert {"station on fixes", "circle on fixes", "survey on fixes", "abort"} <= set(estimated)


def test_one_row_chunks_on_a_mission_of_short_legs(flights):
    """Every row its own chunk (the vertical mission: six legs, 15 000 rows). Caught: the settle candidate
    not carried across chunks."""
    result = flights["paper/vertical.toml"]
    assert_same(streamed(result.log, result.legs, result.max_force, np.arange(len(result.log))),
                expected(result.log, result.legs, result.max_force), "vertical, one row chunks")


def test_small_chunks_around_every_leg_change(flights):
    """Chunks of 1 to 5 rows over the 600 rows either side of each leg change of the tour missions
    (the log cut to those windows, each leg starting at its first row left). Caught: the RMS sum reset
    at every chunk; the settle candidate not carried; the circle's proximity fraction counting the rows
    before proximity; a chunk's rows all given to its first row's leg."""
    for name in ("default.toml", "survey.toml", "valid_tour.toml", "abort"):
        result = flights[name]
        log, leg = result.log, result.log["leg"]
        changes = np.flatnonzero(np.diff(leg)) + 1
        keep = np.zeros(len(log), dtype=bool)
        for change in changes:
            keep[max(0, change - 600):change + 600] = True
        cut = TickLog(log.columns, log.data[keep], log.categories)
        legs = []
        for info in result.legs:
            rows = np.flatnonzero(cut["leg"] == info.index)
            legs.append(dataclasses.replace(info, start_time=float(cut.t[rows[0]])) if rows.size else info)
        rng = np.random.default_rng(3)
        bounds = np.cumsum(rng.integers(1, 6, len(cut)))
        assert_same(streamed(cut, legs, result.max_force, bounds[bounds < len(cut)]),
                    expected(cut, legs, result.max_force), f"{name}, small chunks")


def test_survey_coverage_is_the_same_whole_and_chunked(flights):
    """The coverage of missions/survey.toml: identical (==) whole, in 6000-row chunks, at random and as
    before. Caught: the thinning stride's phase restarted at every chunk."""
    for name in ("survey.toml", "survey on fixes"):
        result = flights[name]
        rows = [i for i, leg in enumerate(result.legs) if leg.horizontal_mode == "rows"]
        want = [expected(result.log, result.legs, result.max_force)[i]["coverage"] for i in rows]
        assert want[0] is not None and 0.0 < want[0] < 1.0
        for bounds in ([], np.arange(0, len(result.log), 6000), np.arange(0, len(result.log), 1001),
                       np.random.default_rng(8).integers(0, len(result.log), 300)):
            got = streamed(result.log, result.legs, result.max_force, bounds)
            assert [got[i]["coverage"] for i in rows] == want


def test_the_summary_is_the_reference_one(flights):
    """mission_summary and leg_metrics feed the whole log as one chunk: equal to before to the last bit."""
    result = flights["default.toml"]
    extra = {"mission": "x", "seed": np.int64(2)}
    want = reference.mission_summary(result.log, result.legs, result.max_force, extra=extra)
    assert difference(mission_summary(result.log, result.legs, result.max_force, extra=extra), want) == 0.0
    for leg in result.legs:
        assert difference(leg_metrics(result.log, leg, result.max_force),
                          reference.to_json_ready(reference.leg_metrics(result.log, leg, result.max_force))) == 0.0


# --- a synthetic log made to be hard ------------------------------------------------------------------

DT = 0.01


def hard_log(seed: int = 11) -> tuple[TickLog, list[LegInfo]]:
    """Five legs, one of them never flown: a short depth-and-line leg (shorter than most chunks) with
    NaN samples and a convergence lost and found again; a depth-and-circle leg whose bearing wraps at
    +-pi many times, reached late, whose estimate appears only halfway (the leg is judged on the true
    radial error, which the early rows must not have dropped); a pitch-and-goto hold, estimated from its
    middle, with every fix status; a line judged without a geometry; and a leg with no rows."""
    rng = np.random.default_rng(seed)
    sizes = (137, 4000, 9000, 800)
    n = sum(sizes)
    t = 50.0 + DT * np.arange(n)
    leg = np.repeat(np.arange(len(sizes), dtype=float), sizes)
    first = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    tau = t - t[first][leg.astype(int)]
    values = {"t": t, "leg": leg, "z": 5.0 + 0.04 * rng.standard_normal(n), "z_ref": 5.0,
              "theta": 0.02 * rng.standard_normal(n), "theta_ref": 0.0,
              "guidance_phase": np.where(tau > 3.0, 2.0, 1.0),
              "cross_track": 1.2 * rng.standard_normal(n),
              "x": 10.0 + rng.standard_normal(n), "y": 20.0 + rng.standard_normal(n)}
    for name in ("f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd"):
        values[name] = 21.5 * (1.0 + 0.02 * rng.standard_normal(n))
    # leg 0: z from above the reference, NaNs in z, cross_track, x and y
    rows0 = slice(0, sizes[0])
    values["z"][rows0] = np.linspace(4.0, 5.1, sizes[0])
    for name in ("z", "cross_track", "x", "theta"):
        values[name][rng.integers(0, sizes[0], 9)] = np.nan
    values["cross_track"][rows0] = np.where(np.arange(sizes[0]) > 60, 0.3 * rng.standard_normal(sizes[0]),
                                            values["cross_track"][rows0])
    values["cross_track"][90] = 1.5  # one miss after converging
    # leg 1: round a circle of radius 5 about (0, 0) at 12 laps in the leg, reached after 3 s
    rows1 = slice(first[1], first[1] + sizes[1])
    angle = 0.3 - 2.0 * np.pi * 12.0 * np.arange(sizes[1]) / sizes[1]
    radius = 5.0 + 0.2 * rng.standard_normal(sizes[1])
    values["x"][rows1], values["y"][rows1] = radius * np.sin(angle), radius * np.cos(angle)
    values["x"][first[1] + 2000] = np.nan
    # leg 2: hold at (10, 20), estimated from its middle on, fixes of every status, outliers
    rows2 = slice(first[2], first[2] + sizes[2])
    for name in ("x_est", "y_est"):
        values[name] = np.full(n, np.nan)
        half = sizes[2] - sizes[2] // 2
        values[name][first[2] + sizes[2] // 2:first[2] + sizes[2]] = 10.0 + rng.standard_normal(half)
        values[name][first[1] + sizes[1] // 2:first[1] + sizes[1]] = 0.0  # the circle too, from its middle
    values["fix_status"] = np.zeros(n)
    values["fix_status"][rows2] = rng.integers(0, 5, sizes[2])
    values["fix_outlier"] = np.where(rng.random(n) < 0.2, 1.0, 0.0)
    values["cross_track"][rows2] = np.nan
    log = tick_log(n, values)

    def info(index, name, vertical, horizontal, geometry, start, end):
        return LegInfo(index=index, name=name, vertical_mode=vertical, horizontal_mode=horizontal,
                       geometry=geometry, until={}, start_time=start, end_time=end, end_condition_met=index != 2)

    ends = t[np.cumsum(sizes) - 1]
    legs = [info(0, "line", "depth", "line", {"start": (0.0, 0.0), "end": (10.0, 0.0)}, t[first[0]], ends[0]),
            info(1, "circle", "depth", "circle", {"center": (0.0, 0.0), "radius": 5.0, "direction": "cw"},
                 t[first[1]], ends[1]),
            info(2, "hold", "pitch", "goto", {"target": (10.0, 20.0), "tolerance": 2.0}, t[first[2]], ends[2]),
            info(3, "line without geometry", "heave", "line", {}, t[first[3]], ends[3]),
            info(4, "never", "depth", "circle", {"center": (0.0, 0.0), "radius": 5.0, "direction": "ccw"},
                 ends[3], ends[3])]
    return log, legs


def test_a_hard_synthetic_log_in_any_chunking():
    """Chunk sizes 1 to 6000 and random boundaries. Caught (and by this test alone): np.unwrap restarted in
    each chunk (the last bearing not carried); the depth overshoot's side taken from each chunk's first
    sample; the true path error accumulated only from the first chunk with an estimate; the navigation
    counts of the rows before the first estimate left out. Also every bug the flown missions catch."""
    log, legs = hard_log()
    want = expected(log, legs, MAX_FORCE)
    assert want[1]["laps"] == pytest.approx(12.0 * 3700 / 4000, abs=0.02) and want[2]["fixes_received"] > 1000
    assert want[4]["ticks"] == 0 and want[0]["time_to_converge"] is not None and "fixes_received" in want[1]
    truth_judged = dataclasses.replace(legs[1], geometry={})  # without its geometry: the logged error
    assert expected(log, [truth_judged], MAX_FORCE)[0]["radial_rms"] != want[1]["radial_rms"]
    rng = np.random.default_rng(5)
    for size in (1, 2, 3, 7, 40, 136, 137, 138, 6000):
        assert_same(streamed(log, legs, MAX_FORCE, np.arange(0, len(log), size)), want, f"size {size}")
    for _ in range(20):
        bounds = np.cumsum(rng.integers(1, 500, 100))
        assert_same(streamed(log, legs, MAX_FORCE, bounds), want, "random")


# --- the p95 buffer, memory and speed -------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 19, 20, 21, 40, 101, 1000, 4321, 20000])
def test_the_p95_of_the_largest_samples_kept_is_numpys(n):
    """_Largest.for_rows(n) fed n samples in random chunks gives np.percentile(samples, 95) exactly, ties
    included, and never holds more than 2 keep samples (keep after the percentile, which cuts it back).
    Caught: keeping ceil(0.05 n) samples (too few); the percentile of the kept ones alone; the percentile
    of the last chunk only."""
    rng = np.random.default_rng(n)
    for samples in (rng.standard_normal(n), rng.integers(0, 4, n).astype(float), np.sort(rng.random(n)),
                    np.sort(rng.random(n))[::-1]):
        largest = metrics._Largest.for_rows(n)
        for part in np.split(samples, np.sort(rng.integers(0, n, 30))):
            largest.add(part)
            assert largest.size <= 2 * largest.keep
        assert largest.percentile(95.0) == float(np.percentile(samples, 95.0))
        assert largest.size <= largest.keep


def test_memory_is_bounded_on_a_long_hold():
    """A 600 000-row goto hold in 6000-row chunks keeps at most 2 (ceil(rows / 20) + 2) holding distances
    after each chunk (the buffer is cut back when it holds more). Caught: keeping ceil(rows / 20) (too
    few)."""
    rows, size = 600_000, 6000
    leg = LegInfo(index=0, name="hold", vertical_mode="depth", horizontal_mode="goto",
                  geometry={"target": (0.0, 0.0), "tolerance": 2.0}, until={}, start_time=0.0,
                  end_time=rows * DT, end_condition_met=True)
    accumulator = LegFiguresAccumulator([leg], MAX_FORCE, max_rows=rows)
    rng = np.random.default_rng(0)
    for k in range(rows // size):
        t = DT * (k * size + np.arange(size))
        accumulator.add(tick_log(size, {"t": t, "x": rng.standard_normal(size), "y": rng.standard_normal(size),
                                        "z": 5.0, "z_ref": 5.0, "theta_ref": 0.0, "guidance_phase": 2.0}))
        largest = accumulator._legs[0].logged.largest
        assert largest.size <= 2 * largest.keep
    assert largest.keep == rows // 20 + 2
    figures = accumulator.figures([leg])[0]
    assert figures["ticks"] == rows and 2.0 < figures["hold_p95"] < 2.8


def test_the_survey_rows_and_transit_in_chunks_of_one_to_five_rows(flights):
    """The rows and waypoints legs of missions/survey.toml (every turn, every segment change) fed 1 to 5 rows at
    a time equal the whole-log reference. Caught: the segment the vehicle is on restarted at each chunk."""
    result = flights["survey.toml"]
    paths = [leg for leg in result.legs if leg.horizontal_mode in ("rows", "waypoints")]
    rows = np.flatnonzero(np.isin(result.log["leg"], [leg.index for leg in paths]))
    cut = TickLog(result.log.columns, result.log.data[rows], result.log.categories)
    bounds = np.cumsum(np.random.default_rng(4).integers(1, 6, len(cut)))
    assert_same(streamed(cut, paths, result.max_force, bounds[bounds < len(cut)]),
                expected(cut, paths, result.max_force), "survey paths, 1-5 row chunks")


def test_a_turn_with_a_later_excursion_in_every_chunking():
    """The right-angle turn of tests/test_metrics.py (its swing back inside, then a larger excursion beyond
    the line that is not the turn's) in chunks of 1 to 7 rows and at random. Caught: the first swing's
    crossing not carried across chunks (the later excursion taken as the overshoot)."""
    from test_metrics import L_PATH, l_path_track

    x, y = l_path_track()
    t = DT * np.arange(x.size)
    log = tick_log(t.size, {"t": t, "x": x, "y": y, "guidance_phase": 2.0})
    legs = [LegInfo(index=0, name="turn", vertical_mode="velocity", horizontal_mode="waypoints", geometry=L_PATH,
                    until={}, start_time=t[0], end_time=t[-1], end_condition_met=True)]
    want = expected(log, legs, MAX_FORCE)
    assert want[0]["turn_overshoot"] == [pytest.approx(1.2)]
    for size in range(1, 8):
        assert_same(streamed(log, legs, MAX_FORCE, np.arange(0, len(log), size)), want, f"size {size}")
    rng = np.random.default_rng(9)
    for _ in range(20):
        assert_same(streamed(log, legs, MAX_FORCE, rng.integers(0, len(log), 12)), want, "random")
