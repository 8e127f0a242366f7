"""The path error of a waypoints or rows leg (maresim.guidance.path_distance, waypoints.path_error_of) and the
segment-by-segment figures (maresim.report.metrics._Segments) stay exact when they stop being quadratic in
the number of segments: against a brute-force distance written anew, against the exhaustive search they
replaced (bit for bit), on the shipped survey as flown, and on a 10,000-point spiral."""

from __future__ import annotations

import math

import numpy as np
import pytest

import reference_metrics as reference
from maresim.flight.mission_run import fly
from maresim.guidance.path_distance import PathDistance
from maresim.guidance.waypoints import path_error_of
from maresim.mission.loading import load_mission
from maresim.missions import DEFAULT_MISSION
from maresim.report.metrics import LegFiguresAccumulator, leg_metrics
from maresim.sim.legs import LegInfo
from maresim.sim.log import TickLog
from synthetic import tick_log

MAX_FORCE = np.full(4, 21.5)


def brute_force(x: float, y: float, points) -> float:
    """The signed distance of (x, y) to the polyline, segment by segment: the nearest point of each segment
    from its parameter s in [0, 1], the first segment among equally near ones, positive to its right (x north,
    y east: the cross product of the direction and the offset is positive there)."""
    best, signed = math.inf, math.nan
    for (ax, ay), (bx, by) in zip(points[:-1], points[1:]):
        dx, dy = bx - ax, by - ay
        s = min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)))
        distance = math.dist((x, y), (ax + s * dx, ay + s * dy))
        if distance < best:
            best, signed = distance, distance if dx * (y - ay) - dy * (x - ax) >= 0.0 else -distance
    return signed


def exhaustive(x: np.ndarray, y: np.ndarray, points) -> np.ndarray:
    """The search path_error_of made before the tree: every segment for every position (rows x segments)."""
    points = np.asarray(points, dtype=float)
    best, signed = np.full(x.shape, np.inf), np.full(x.shape, np.nan)
    for (x1, y1), (x2, y2) in zip(points[:-1], points[1:]):
        length = math.hypot(x2 - x1, y2 - y1)
        cx, cy = (x2 - x1) / length, (y2 - y1) / length
        along = np.clip((x - x1) * cx + (y - y1) * cy, 0.0, length)
        distance = np.hypot(x - (x1 + along * cx), y - (y1 + along * cy))
        side = np.where(-(x - x1) * cy + (y - y1) * cx >= 0.0, 1.0, -1.0)
        closer = distance < best
        best, signed = np.where(closer, distance, best), np.where(closer, side * distance, signed)
    return signed


def spiral(count: int, spacing: float = 5.0, gap: float = 30.0) -> np.ndarray:
    """An Archimedean spiral (rings ``gap`` m apart) of ``count`` points about ``spacing`` m apart."""
    theta = [4.0 * math.pi]
    for _ in range(count - 1):
        theta.append(theta[-1] + spacing / (gap * theta[-1] / (2.0 * math.pi)))
    radius = gap * np.array(theta) / (2.0 * math.pi)
    return np.column_stack([radius * np.cos(theta), radius * np.sin(theta)])


def along(points: np.ndarray, step: float, offset: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``step`` m apart along the path, swinging up to ``offset`` m either side of it, with noise."""
    rng = np.random.default_rng(seed)
    steps = points[1:] - points[:-1]
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    starts = np.concatenate(([0.0], np.cumsum(lengths)))
    s = np.arange(0.0, starts[-1], step)
    k = np.minimum(np.searchsorted(starts, s, side="right") - 1, len(lengths) - 1)
    fraction = ((s - starts[k]) / lengths[k])[:, None]
    normal = np.column_stack([-steps[k, 1], steps[k, 0]]) / lengths[k, None]
    swing = offset * np.sin(s / 7.0) + 0.1 * rng.standard_normal(s.size)
    position = points[k] + fraction * steps[k] + swing[:, None] * normal
    return position[:, 0].copy(), position[:, 1].copy()


def test_the_path_error_is_the_nearest_segment_as_brute_force_finds_it():
    """A zigzag of 40 sharp, uneven segments; positions on it, near it, far from it, on its vertices, and not
    finite: equal to brute_force to 1e-12 m. And a tie: halfway between two parallel segments flown the same
    way, 3 m to the right of the first and 3 m to the left of the last, the first wins (+3). Planted bugs it
    catches: the leaf's segment taken one off (``self.segment[nodes] + 1``): errors of metres; the last of
    equally near segments taken (the lexsort without its segment key, reversed): -3."""
    rng = np.random.default_rng(7)
    points = np.column_stack([np.arange(41) * 3.0 + rng.uniform(0, 2, 41), rng.uniform(-20, 20, 41)])
    x = np.concatenate([rng.uniform(-30, 160, 3000), points[:, 0], [np.nan, 1.0, np.inf]])
    y = np.concatenate([rng.uniform(-50, 50, 3000), points[:, 1], [1.0, np.nan, 0.0]])
    expected = np.array([brute_force(a, b, points) if math.isfinite(a) and math.isfinite(b) else math.nan
                         for a, b in zip(x, y)])
    found = path_error_of(x, y, {"points": points.tolist()})
    assert found.shape == x.shape
    assert np.array_equal(np.isnan(found), np.isnan(expected)) and np.isnan(found[-3:]).all()
    assert np.allclose(found, expected, rtol=0.0, atol=1e-12, equal_nan=True)
    # north along y = 0, round by the west, north again along y = 6
    loop = [[0.0, 0.0], [10.0, 0.0], [10.0, -4.0], [-5.0, -4.0], [-5.0, 6.0], [10.0, 6.0]]
    between = np.linspace(1.0, 9.0, 5)
    assert [brute_force(a, 3.0, loop) for a in between] == [3.0] * 5
    assert path_error_of(between, np.full(5, 3.0), {"points": loop}).tolist() == [3.0] * 5


@pytest.mark.parametrize("count, step, offset", [(2, 0.3, 4.0), (9, 0.2, 2.0), (300, 0.5, 20.0), (3000, 2.0, 1.0)])
def test_the_tree_gives_the_exhaustive_search_bit_for_bit(count, step, offset):
    """On spirals of 2 to 3,000 points (trees of one to four levels), a track along them and positions
    anywhere around them: the very floats of the exhaustive search. Planted bug it catches: MARGIN = -1e-3 (a
    box searched only when nearer than the segment found: the nearest segment missed where a box ties it)."""
    points = spiral(count)
    x, y = along(points, step, offset, seed=count)
    rng = np.random.default_rng(count)
    low, high = points.min(axis=0) - 50.0, points.max(axis=0) + 50.0
    x = np.concatenate([x, rng.uniform(low[0], high[0], 2000)])
    y = np.concatenate([y, rng.uniform(low[1], high[1], 2000)])
    assert np.array_equal(PathDistance(points).signed(x, y), exhaustive(x, y, points))


@pytest.fixture(scope="module")
def survey():
    return fly(load_mission(DEFAULT_MISSION.parent / "survey.toml"))


def test_the_shipped_survey_path_errors_are_those_of_the_exhaustive_search(survey):
    """The rows and waypoints legs of the shipped survey as flown: each leg's true path error from the tree is
    the exhaustive search's, bit for bit (the figure log's path_error column and the experiments')."""
    log = survey.log
    paths = [leg for leg in survey.legs if leg.horizontal_mode in ("rows", "waypoints")]
    assert {leg.horizontal_mode for leg in paths} == {"rows", "waypoints"}
    for leg in paths:
        rows = log["leg"] == leg.index
        x, y = log["x"][rows], log["y"][rows]
        assert x.size > 100
        assert np.array_equal(path_error_of(x, y, leg.geometry), exhaustive(x, y, leg.geometry["points"]))


def _close(value, expected) -> bool:
    """Equal to 1e-12 (relative, or absolute below 1), None where None is expected; lists entry by entry."""
    if isinstance(expected, list):
        return isinstance(value, list) and len(value) == len(expected) and all(map(_close, value, expected))
    if expected is None or value is None:
        return value is expected
    return abs(value - expected) <= 1e-12 * max(1.0, abs(expected))


def _spiral_leg(points: np.ndarray, t: np.ndarray) -> LegInfo:
    return LegInfo(index=0, name="spiral", vertical_mode="velocity", horizontal_mode="waypoints",
                   geometry={"points": points.tolist(), "law": "paper"}, until={}, start_time=float(t[0]),
                   end_time=float(t[-1]), end_condition_met=True)


def test_segment_figures_of_a_long_path_equal_the_tick_by_tick_reference():
    """A 600-point spiral flown by a made-up track (ticks 0.2 m apart, up to 1.5 m off), fed in chunks of
    uneven sizes: the per-segment and leg figures equal reference_metrics.straight_figures (each tick's segment
    found tick by tick from the definition in docs/missions.md) to 1e-12. Planted bug it catches: the end of a
    segment found one tick late in _Segments._first_past (``begin + int(passed[0]) + 1``)."""
    points = spiral(600)
    x, y = along(points, 0.2, 1.5, seed=3)
    t = 0.125 * np.arange(x.size)
    leg = _spiral_leg(points, t)
    log = tick_log(t.size, {"t": t, "x": x, "y": y, "cross_track": 0.0, "guidance_phase": 2.0})
    accumulator = LegFiguresAccumulator([leg], MAX_FORCE, max_rows=len(log))
    cuts = np.cumsum(np.random.default_rng(5).integers(1, 3000, 40))
    bounds = np.unique(np.concatenate(([0], cuts[cuts < len(log)], [len(log)])))
    for begin, end in zip(bounds[:-1], bounds[1:]):
        accumulator.add(TickLog(log.columns, log.data[begin:end], log.categories))
    figures = accumulator.figures([leg])[0]
    whole, lists = reference.straight_figures(t, x, y, leg.geometry, float(t[0]))
    names = ("segment_time_to_converge", "segment_cross_track_rms", "segment_cross_track_max", "turn_time",
             "turn_overshoot")
    for name, expected in zip(names, lists):
        assert _close(figures[name], expected), name
    assert _close(figures["turn_overshoot_max"], lists[5])
    for name, value in whole.items():
        assert _close(figures[name], value), name
    whole_log = leg_metrics(log, leg, MAX_FORCE)  # the chunking changes nothing but the rounding of sums
    assert whole_log.keys() == figures.keys()
    assert all(_close(figures[key], whole_log[key]) if not isinstance(whole_log[key], str) else
               figures[key] == whole_log[key] for key in figures)
    assert sum(time is not None for time in figures["segment_time_to_converge"]) > 300  # most converge (433)
