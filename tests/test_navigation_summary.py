"""The summary's navigation figures (issue 22): the estimate's true error (RMS, max, the fraction within
the filter's own 95 % region) on logs with known errors and sigmas, against hand computation; the acoustic
ranges received, rejected and lost per leg against a hand-built ranges table; and on a real flight on
acoustic positioning, against the log's true and estimated columns.

Every test names the bug it was seen to catch, planted in a scratch copy of src/ (then reverted).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from maresim.report.metrics import LegFiguresAccumulator, leg_metrics, mission_summary
from maresim.sim.legs import LegInfo
from synthetic import tick_log

MAX_FORCE = np.full(4, 21.5)
FIXTURES = Path(__file__).parent / "fixtures" / "missions"
CHI2_95 = 5.991  # chi-square, 2 degrees of freedom, 95 %: from a table

# (e_x, e_y, sigma_x, sigma_y) of each tick, and whether it is inside (e_x/s_x)^2 + (e_y/s_y)^2 <= 5.991
TICKS = [
    (3.0, 4.0, 1.0, 1.0, False),    # 25
    (0.0, 0.0, 1.0, 1.0, True),     # 0
    (3.0, 0.0, 1.0, 10.0, False),   # 9 (0.09 with the sigmas swapped)
    (0.0, -20.0, 1.0, 10.0, True),  # 4 (400 with the sigmas swapped)
    (2.0, 0.0, 1.0, 1.0, True),     # 4 (out against sqrt(5.991) = 2.45)
    (1.6, 1.8, 1.0, 1.0, True),     # 5.80
    (1.7, 1.8, 1.0, 1.0, False),    # 6.13
    (0.0, 0.0, 0.0, 0.0, True),     # a filter sure and right
    (0.5, 0.0, 0.0, 1.0, False),    # a filter sure and wrong
    (1.0, 1.0, np.nan, 1.0, None),  # no sigma: in the error's figures, not judged
]


def _leg(index: int, start: float, end: float, name: str = "leg") -> LegInfo:
    return LegInfo(index=index, name=f"{name}{index}", vertical_mode="depth", horizontal_mode="heading", geometry={},
                   until={}, start_time=start, end_time=end, end_condition_met=True)


def _log(ticks=TICKS, leg=None, dt: float = 1.0):
    n = len(ticks)
    ex, ey, sx, sy, _ = (np.array(column, dtype=float) for column in zip(*[(*tick[:4], 0.0) for tick in ticks]))
    x, y = np.linspace(10.0, 40.0, n), np.linspace(-5.0, 7.0, n)
    return tick_log(n, {"t": dt * np.arange(n), "leg": 0.0 if leg is None else leg, "x": x, "y": y,
                        "x_est": x + ex, "y_est": y + ey, "sigma_x": sx, "sigma_y": sy, "fix_status": 0.0})


def test_error_rms_max_and_within_own_95_against_hand_computation():
    """Hand: |e| = 5, 0, 3, 20, 2, 2.408, 2.476, 0, 0.5, 1.414: RMS over all ten, max 20; inside the 95 %
    ellipse 5 of the 9 ticks with sigmas. Planted: sigma_x used for y (4 of 9: failed); the squared
    ratios compared with sqrt(5.991) (failed); the error squared twice in the RMS (failed); a zero
    sigma's 0 / 0 counted outside (failed)."""
    figures = leg_metrics(_log(), _leg(0, 0.0, 9.0), MAX_FORCE)
    sizes = [math.hypot(ex, ey) for ex, ey, *_ in TICKS]
    assert figures["estimation_error_rms"] == pytest.approx(math.sqrt(sum(s * s for s in sizes) / len(sizes)),
                                                            rel=1e-12)
    assert figures["estimation_error_max"] == pytest.approx(20.0, rel=1e-12)
    judged = [tick[4] for tick in TICKS if tick[4] is not None]
    assert figures["estimation_error_within_own_95_fraction"] == pytest.approx(sum(judged) / len(judged), rel=1e-12)
    assert sum(judged) / len(judged) == pytest.approx(5 / 9)
    for ex, ey, sx, sy, inside in TICKS:  # the table's own verdicts, by the chi-square table's 5.991
        if inside is not None:
            ratio = sum(0.0 if e == 0.0 else (e / s if s else math.inf) ** 2 for e, s in ((ex, sx), (ey, sy)))
            assert (ratio <= CHI2_95) == inside


def test_the_figures_are_the_same_fed_in_any_chunks():
    """Fed one, two or three rows at a time the figures equal the whole log's. Planted: the within count
    replaced at each chunk instead of added to (failed)."""
    log, leg = _log(), _leg(0, 0.0, 9.0)
    whole = leg_metrics(log, leg, MAX_FORCE)
    for rows in (1, 2, 3):
        accumulator = LegFiguresAccumulator([leg], MAX_FORCE, max_rows=len(log))
        for chunk in log.chunks(rows):
            accumulator.add(chunk)
        chunked = accumulator.figures([leg])[0]
        for key in ("estimation_error_rms", "estimation_error_max", "estimation_error_within_own_95_fraction"):
            assert chunked[key] == pytest.approx(whole[key], rel=1e-12), (rows, key)


def test_no_sigma_gives_none_and_no_estimate_gives_no_navigation_figures():
    """A leg whose ticks all lack a sigma has an error but no within fraction (None, not NaN or 0); a
    leg without an estimate has none of the figures. Planted: the fraction's empty case returning 0.0
    (failed)."""
    no_sigma = [(1.0, 0.0, np.nan, np.nan, None)] * 3
    figures = leg_metrics(_log(no_sigma), _leg(0, 0.0, 2.0), MAX_FORCE)
    assert figures["estimation_error_max"] == pytest.approx(1.0)
    assert figures["estimation_error_within_own_95_fraction"] is None
    truth = tick_log(3, {"t": np.arange(3.0), "leg": 0.0})
    assert "estimation_error_max" not in leg_metrics(truth, _leg(0, 0.0, 2.0), MAX_FORCE)


# Two legs, [0, 10) and [10, 20] (the last one's end included); (beacon, t_emit, t_receive, status).
RANGES = [
    ("A", 0.0, 0.2, "accepted"),
    ("B", 2.0, 2.3, "rejected"),
    ("C", 4.0, np.nan, "lost"),
    ("A", 6.0, np.nan, "beyond_range"),
    ("B", 8.0, 8.3, "reset"),
    ("C", 9.9, 10.4, "rejected"),     # emitted in leg 0, received in leg 1
    ("A", 10.0, 10.2, "accepted"),    # emitted at leg 1's start: leg 1's
    ("B", 12.0, np.nan, "lost"),
    ("C", 14.0, 14.2, "accepted"),
    ("A", 19.9, 20.3, "accepted"),    # received after the run's end
    ("B", 20.0, 20.2, "rejected"),    # at the last leg's end: counted
    ("C", 21.0, 21.2, "accepted"),    # after the run: no leg's
]
#: By hand from RANGES: leg 0 received 4 (accepted, rejected, reset, rejected), rejected 2, lost 2;
#: leg 1 received 4 (accepted, accepted, accepted, rejected), rejected 1, lost 1.
EXPECTED = [{"ranges_received": 4, "ranges_rejected": 2, "ranges_lost": 2},
            {"ranges_received": 4, "ranges_rejected": 1, "ranges_lost": 1}]


def _ranges(rows=RANGES) -> pd.DataFrame:
    beacon, t_emit, t_receive, status = zip(*rows) if rows else ((), (), (), ())
    lost = np.isnan(np.asarray(t_receive, dtype=float))
    measured = np.where(lost, np.nan, 100.0)
    return pd.DataFrame({"beacon": list(beacon), "t_emit": np.asarray(t_emit, dtype=float),
                         "t_receive": np.asarray(t_receive, dtype=float), "range": measured,
                         "predicted": np.full(len(rows), 100.0), "innovation": np.zeros(len(rows)),
                         "status": list(status)})


def _two_legs():
    t = np.arange(0.0, 20.0 + 1e-9, 0.5)
    n = t.size
    log = tick_log(n, {"t": t, "leg": (t >= 10.0).astype(float), "x": t, "y": 0.0 * t, "x_est": t + 0.1,
                       "y_est": 0.0 * t, "sigma_x": 1.0, "sigma_y": 1.0, "fix_status": 0.0})
    return log, [_leg(0, 0.0, 10.0), _leg(1, 10.0, 20.0)]


def test_ranges_per_leg_against_a_hand_built_table():
    """Each leg counts the ranges emitted in it (t_emit), the last leg's end included. Planted: t_receive
    used for the leg (leg 0 rejected 1, leg 1 received 4 with the one after the run: failed); a leg's
    end included for every leg (the range at 10 s counted twice: failed); "beyond_range" counted as
    received (failed); "reset" counted as rejected (failed)."""
    log, legs = _two_legs()
    summary = mission_summary(log, legs, MAX_FORCE, ranges=_ranges())
    for figures, expected in zip(summary["legs"], EXPECTED, strict=True):
        assert {key: figures[key] for key in expected} == expected
        assert all(type(figures[key]) is int for key in expected)
    accumulator = LegFiguresAccumulator(legs, MAX_FORCE)
    accumulator.add(log)
    assert [{key: leg[key] for key in EXPECTED[0]} for leg in accumulator.figures(legs, _ranges())] == EXPECTED


def test_no_ranges_table_no_range_figures_and_an_empty_one_counts_zero():
    """Planted: the range figures added with ranges=None (as zeros: failed)."""
    log, legs = _two_legs()
    without = mission_summary(log, legs, MAX_FORCE)
    assert not any(key.startswith("ranges_") for leg in without["legs"] for key in leg)
    empty = mission_summary(log, legs, MAX_FORCE, ranges=_ranges([]))
    assert [leg["ranges_received"] for leg in empty["legs"]] == [0, 0]
    assert [leg["ranges_lost"] for leg in empty["legs"]] == [0, 0]


@pytest.mark.parametrize("column, value, message", [
    ("status", "dropped", r"ranges row 3: status = 'dropped': must be one of travelling, accepted, rejected"),
    ("t_emit", np.nan, r"ranges row 3: t_emit = nan: must be finite"),
])
def test_a_bad_ranges_table_is_refused_naming_the_row(column, value, message):
    """Planted: unknown statuses ignored (the row silently left out of every count: failed)."""
    log, legs = _two_legs()
    table = _ranges()
    table.loc[3, column] = value
    with pytest.raises(ValueError, match=message):
        mission_summary(log, legs, MAX_FORCE, ranges=table)
    with pytest.raises(ValueError, match="no column 't_emit'"):
        mission_summary(log, legs, MAX_FORCE, ranges=table.drop(columns="t_emit"))


@pytest.fixture(scope="module")
def flown():
    """The fixture on acoustic fixes (dropout, outliers, latency, noisy sensors), 150 s, without its outage
    and faults: a dive and a line."""
    from maresim.flight.mission_run import fly, summary_of
    from maresim.mission.loading import mission_from_dict

    path = FIXTURES / "valid_faults.toml"
    data = tomllib.loads(path.read_text())
    data["max_time"] = 150.0
    data["positioning"].pop("outages")
    data.pop("faults")
    result = fly(mission_from_dict(data, source=str(path), base_dir=path.parent))
    return result, summary_of(result)


def test_a_real_flight_on_fixes_reports_the_error_of_its_log(flown):
    """The summary's RMS, max and within fraction of each leg equal those computed here from the log's
    true x, y and its x_est, y_est, sigma_x, sigma_y (every tick logged: the mission has no [log] rate).
    Measured: dive 2.65 m RMS, line 0.69 m; within the 95 % region: 100 % and 97.3 %. Planted: x_est - x used for both
    axes in the within test (failed)."""
    result, summary = flown
    log = result.log
    assert len(log) == 15001
    for leg, figures in zip(result.legs, summary["legs"], strict=True):
        rows = log["leg"] == leg.index
        ex, ey = log["x_est"][rows] - log["x"][rows], log["y_est"][rows] - log["y"][rows]
        size = np.sqrt(ex ** 2 + ey ** 2)
        assert figures["estimation_error_rms"] == pytest.approx(float(np.sqrt(np.mean(size ** 2))), rel=1e-9)
        assert figures["estimation_error_max"] == pytest.approx(float(size.max()), rel=1e-12)
        inside = (ex / log["sigma_x"][rows]) ** 2 + (ey / log["sigma_y"][rows]) ** 2 <= CHI2_95
        assert figures["estimation_error_within_own_95_fraction"] == pytest.approx(float(np.mean(inside)), abs=1e-3)
