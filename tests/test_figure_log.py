"""The bounded figure log (maresim.report.figure_log): its bounds, what survives the thinning (peaks, leg
boundaries, gaps) and that where the chunks end changes nothing.

Each test names the bug it was seen to catch, planted in a scratch copy of figure_log.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from maresim.report.figure_log import FIX_COLUMNS, PLAN_COLUMNS, SERIES_COLUMNS, FigureLog, summarize
from maresim.sim.log import TickLog

COLUMNS = tuple(dict.fromkeys(("t", *PLAN_COLUMNS, *FIX_COLUMNS, *SERIES_COLUMNS)))
STATUS = ("none", "accepted", "rejected")
DT = 0.01


def made_up_log(rows: int, *, seed: int = 0, legs: tuple[int, ...] = ()) -> TickLog:
    """``rows`` ticks at 100 Hz: a wandering path, noisy series, a fix every 200 ticks (one in 25 rejected);
    ``legs`` the first tick of every leg after the first."""
    rng = np.random.default_rng(seed)
    data = np.zeros((rows, len(COLUMNS)))
    column = {name: data[:, index] for index, name in enumerate(COLUMNS)}
    column["t"][:] = DT * np.arange(rows)
    heading = np.cumsum(rng.normal(0.0, 0.02, rows))
    column["x"][:] = np.cumsum(0.006 * np.cos(heading))
    column["y"][:] = np.cumsum(0.006 * np.sin(heading))
    column["x_est"][:] = column["x"] + rng.normal(0.0, 0.3, rows)
    column["y_est"][:] = column["y"] + rng.normal(0.0, 0.3, rows)
    for name in SERIES_COLUMNS:
        column[name][:] = np.sin(column["t"] / 7.0) + rng.normal(0.0, 0.05, rows)
    column["fix_x"][:] = np.nan
    column["fix_y"][:] = np.nan
    fixes = np.arange(0, rows, 200)
    column["fix_x"][fixes] = column["x"][fixes] + rng.normal(0.0, 1.5, fixes.size)
    column["fix_y"][fixes] = column["y"][fixes] + rng.normal(0.0, 1.5, fixes.size)
    column["fix_status"][fixes] = np.where(np.arange(fixes.size) % 25 == 7, 2.0, 1.0)
    column["leg"][:] = np.searchsorted(np.asarray(legs, dtype=np.int64), np.arange(rows), side="right")
    return TickLog(columns=COLUMNS, data=data, categories={"fix_status": STATUS})


def fed(log: TickLog, chunk: int, bins: int):
    return summarize(log, chunk=chunk, bins=bins)


def fed_log(log: TickLog, bins: int, chunk: int = 6000, legs=()) -> FigureLog:
    """A FigureLog fed ``log`` in chunks of ``chunk`` rows (to look at its state, which summarize hides)."""
    figure_log = FigureLog(bins, legs=legs)
    for start in range(0, len(log), chunk):
        figure_log.add(TickLog(columns=log.columns, data=log.data[start:start + chunk], categories=log.categories))
    return figure_log


def test_the_state_stays_bounded_over_a_million_rows():
    """Planted: the plan path's buffer as long as the run (never full, so its spacing never doubles): it
    holds half a million rows."""
    bins = 2000
    figure_log = fed_log(made_up_log(1_000_000, legs=(1000, 400_000)), bins)
    summary = figure_log.summary()
    assert summary.rows == 1_000_000
    assert bins <= figure_log.count <= 2 * bins
    assert len(summary.series) <= 4 * bins
    assert len(summary.plan) <= 2 * (2 * bins) + 2 * 3 + 1  # two paths, a leg's ends, the last tick
    assert all(sample.rows.shape[0] <= 2 * bins for sample in figure_log.fix_samples.values())
    assert summary.fix_counts == {"accepted": 4800, "rejected": 200}
    assert figure_log.nbytes() < 2.6e6  # measured 2.41 MB


def test_a_one_tick_spike_and_dip_survive():
    """Planted: only the minimum of a bucket kept (the maximum dropped): the spike is lost."""
    log = made_up_log(123_457)
    column = log.columns.index("f_port")
    log.data[77_777, column] = 40.0
    log.data[99_999, column] = -40.0
    summary = fed(log, 6000, 500)
    values, t = summary.series["f_port"], summary.series.t
    assert values.max() == 40.0 and values.min() == -40.0
    bucket = 128 * DT  # 123,457 ticks in at most 1,000 buckets: 128 ticks each; drawn at its first or last tick
    assert abs(t[values.argmax()] - 77_777 * DT) < bucket
    assert abs(t[values.argmin()] - 99_999 * DT) < bucket
    series = summary.series
    assert np.all(np.diff(series.t) >= 0.0)  # in time order
    for name in SERIES_COLUMNS:  # every value drawn is one a tick had, none made up
        assert np.all(np.isin(series[name], log[name])), name


@pytest.mark.parametrize("chunk", [1000, 5999, 6000])
def test_every_leg_starts_and_ends_on_its_own_ticks(chunk):
    """Planted: a leg that starts on the first row of a chunk lost the previous leg's last tick (which was
    in the chunk before); with a chunk of 6000 the leg boundary at 12000 falls there."""
    starts = (12_000, 30_001, 30_002, 77_000)
    log = made_up_log(100_000, legs=starts)
    plan = fed(log, chunk, 200).plan
    t, leg = plan.t, plan["leg"]
    for index, first in enumerate((0, *starts)):
        last = (*starts, len(log))[index] - 1
        rows = np.flatnonzero(leg == index)
        assert t[rows[0]] == pytest.approx(first * DT) and t[rows[-1]] == pytest.approx(last * DT), index
    assert t[-1] == log.t[-1] and plan["x"][-1] == log["x"][-1]  # the end marker on the last tick
    assert np.all(np.diff(t) > 0.0)


def test_where_the_chunks_end_changes_nothing():
    """Planted: the partly filled last bucket of a chunk dropped instead of continued by the next chunk;
    the stride of the fixes restarted at every chunk (ordinals counted from the chunk's start). Each makes
    the arrays from chunks of 1,000 and of 7,777 rows differ."""
    log = made_up_log(333_333, legs=(5000, 200_000))
    small, odd = fed(log, 1000, 300), fed(log, 7777, 300)
    for part in ("series", "plan", "fixes"):
        assert np.array_equal(getattr(small, part).data, getattr(odd, part).data, equal_nan=True), part
    assert small.fix_counts == odd.fix_counts
    whole = fed(log, len(log), 300)
    for part in ("series", "plan", "fixes"):
        assert np.array_equal(getattr(whole, part).data, getattr(small, part).data, equal_nan=True), part
    assert whole.fix_counts == small.fix_counts


def test_gaps_stay_gaps():
    """Planted: a bucket without a finite value dropped (or its NaN replaced by the bucket's neighbour):
    the gap is bridged by a line."""
    log = made_up_log(200_000)
    column = log.columns.index("V_horizontal")
    log.data[50_000:90_000, column] = np.nan
    log.data[120_001, column] = np.nan  # one NaN tick among finite ones: no gap at this scale
    series = fed(log, 6000, 400).series
    t, values = series.t, series["V_horizontal"]
    bucket = 256 * DT  # 200,000 ticks in at most 800 buckets: 256 ticks each
    inside = (t > 50_000 * DT + bucket) & (t < 90_000 * DT - bucket)
    assert inside.any() and np.all(np.isnan(values[inside]))
    assert np.all(np.isfinite(values[~((t >= 50_000 * DT - bucket) & (t <= 90_000 * DT + bucket))]))


def test_short_runs_are_kept_tick_by_tick():
    """Up to 2 * bins ticks, the series are the ticks themselves (what the figures of a whole log show).
    Planted: two rows per bucket even at a width of one tick (doubled rows)."""
    log = made_up_log(700)
    series = fed(log, 64, 400).series
    assert np.array_equal(series.t, log.t)
    assert np.array_equal(series["z"], log["z"])


def test_a_long_hold_on_a_round_coordinate_leaves_the_transit_its_curves():
    """A transit of 100 m, then 10^6 ticks of holding with centimetre jitter on y = 0 (a goto target
    on round coordinates). Planted: the plan grid through (0, 0): every jitter across y = 0 crosses a
    grid line at every spacing, the spacing runs to its end and the rows are halved by count, leaving the
    transit a few segments."""
    transit, hold = 20_000, 1_000_000
    log = made_up_log(transit + hold)
    column = {name: log.data[:, index] for index, name in enumerate(log.columns)}
    s = np.linspace(0.0, 1.0, transit)
    column["x"][:transit], column["y"][:transit] = 100.0 * s, 30.0 * np.sin(np.pi * s)
    jitter = np.random.default_rng(3).normal(0.0, 0.02, (hold, 2))
    column["x"][transit:], column["y"][transit:] = 100.0 + jitter[:, 0], jitter[:, 1]
    summary = fed(log, 6000, 500)
    plan = summary.plan
    during = plan.t < transit * DT
    assert np.count_nonzero(during) >= 100
    steps = np.hypot(np.diff(plan["x"][during]), np.diff(plan["y"][during]))
    assert steps.max() < 2.0  # metres between the rows kept along the transit


def test_the_figures_of_the_summary_say_what_those_of_the_whole_log_say():
    """Every figure drawn from a FigureLog fed in chunks has the legend entries, the leg marks and the
    axis limits the whole log gives (the count of rejected fixes the exact one, not that of the rows
    kept). Planted: the rejected count taken from the fixes kept (thinned)."""
    from maresim.report.mission_figures import FIGURE_NAMES, mission_figure
    from maresim.sim.legs import LegInfo

    starts = (0, 30_000, 250_000)
    log = made_up_log(400_000, legs=starts[1:])
    legs = [LegInfo(index=k, name=f"leg {k}", vertical_mode="depth", horizontal_mode="goto",
                    geometry={"target": (0.0, 0.0), "tolerance": 2.0}, until={}, start_time=start * DT,
                    end_time=((*starts[1:], len(log))[k] - 1) * DT, end_condition_met=True)
              for k, start in enumerate(starts)]
    figure_log = fed_log(log, 30, legs=legs)  # at most 60 fixes of a status kept: the 80 rejected ones thinned too
    assert all(len(sample.rows) <= 60 for sample in figure_log.fix_samples.values())
    inputs = {"legs": legs, "current": (0.1, 0.2, 0.0), "max_force": np.full(4, 21.5), "title": "t"}
    for name in FIGURE_NAMES:
        whole, part = mission_figure(name, log, **inputs), mission_figure(name, figure_log, **inputs)
        for axis, other in zip(whole.axes, part.axes, strict=True):
            legend, other_legend = axis.get_legend(), other.get_legend()  # none: a panel without one (path error)
            assert [t.get_text() for t in (legend.get_texts() if legend else ())] == [
                t.get_text() for t in (other_legend.get_texts() if other_legend else ())]
            assert [t.get_text() for t in axis.texts] == [t.get_text() for t in other.texts]
            if name != "plan.png":  # the plan's limits follow the points drawn (equal aspect, data limits)
                assert np.allclose(axis.get_ylim(), other.get_ylim())
                assert np.allclose(axis.get_xlim(), other.get_xlim(), rtol=1e-3)  # the envelope of a whole
                # log may end a run of ticks before its last tick, the summary's last bucket ends on it
        if name == "plan.png":
            texts = [t.get_text() for t in part.axes[0].get_legend().get_texts()]
            assert "fixes rejected (80; shown within 30 m)" in texts


def test_an_empty_log_gives_an_empty_summary():
    """A run of no tick (fed only empty chunks) has nothing to draw, not an error. Seen: summary() indexed
    the last tick, which there is not (TypeError)."""
    summary = summarize(made_up_log(0))
    assert summary.rows == 0
    assert len(summary.series) == len(summary.plan) == len(summary.fixes) == 0
    assert summary.fix_counts == {}


def test_write_mission_figures_takes_a_figure_logs_summary_once(tmp_path, monkeypatch):
    """The figures of a FigureLog are drawn from one summary. Seen: every figure took its own (five copies
    of the state's arrays)."""
    from maresim.report.mission_figures import FIGURE_NAMES, write_mission_figures
    from maresim.sim.legs import LegInfo

    legs = [LegInfo(index=0, name="leg 0", vertical_mode="depth", horizontal_mode="goto",
                    geometry={"target": (0.0, 0.0), "tolerance": 2.0}, until={}, start_time=0.0,
                    end_time=2999 * DT, end_condition_met=True)]
    figure_log = FigureLog(50, legs=legs)
    figure_log.add(made_up_log(3000))
    taken = []
    summary = FigureLog.summary
    monkeypatch.setattr(FigureLog, "summary", lambda self: taken.append(1) or summary(self))
    written = write_mission_figures(figure_log, legs, current=(0.1, 0.2, 0.0), max_force=np.full(4, 21.5),
                                    title="t", out_dir=tmp_path)
    assert [path.name for path in written] == list(FIGURE_NAMES)
    assert len(taken) == 1


def test_the_path_error_and_the_estimate_error_are_those_of_the_true_state_whatever_the_chunks():
    """The summary's path_error is, bucket by bucket, the extremes of the true cross-track of each leg
    computed here (a line north along y = 0: e = y; a goto target at the origin: the distance to it), and
    x_error, y_error those of x_est - x, y_est - y; the same for chunks of 997 and 6000 rows, and NaN
    for a leg without geometry. A figure log fed without the legs is refused by the path-error figure.
    Planted: the path error of the estimate (x_est, y_est) instead of the truth; a leg's path error taken
    from the next leg's geometry."""
    from maresim.report.mission_figures import path_error_figure
    from maresim.sim.legs import LegInfo

    starts = (0, 4000, 9000)
    log = made_up_log(12_000, legs=starts[1:])
    legs = [LegInfo(index=0, name="line", vertical_mode="depth", horizontal_mode="line",
                    geometry={"start": (-100.0, 0.0), "end": (100.0, 0.0)}, until={}, start_time=0.0,
                    end_time=3999 * DT, end_condition_met=True),
            LegInfo(index=1, name="goto", vertical_mode="depth", horizontal_mode="goto",
                    geometry={"target": (0.0, 0.0), "tolerance": 2.0}, until={}, start_time=4000 * DT,
                    end_time=8999 * DT, end_condition_met=True),
            LegInfo(index=2, name="drift", vertical_mode="depth", horizontal_mode="velocity", geometry={}, until={},
                    start_time=9000 * DT, end_time=11_999 * DT, end_condition_met=True)]
    x, y, leg = log["x"], log["y"], log["leg"]
    truth = np.where(leg == 0, y, np.where(leg == 1, np.hypot(x, y), np.nan))
    expected = {"path_error": truth, "x_error": log["x_est"] - x, "y_error": log["y_est"] - y}
    summaries = [summarize(log, chunk=chunk, bins=500, legs=legs) for chunk in (997, 6000)]
    first = summaries[0].series
    assert all(np.array_equal(s.series.data, first.data, equal_nan=True) for s in summaries[1:])
    width = 16  # 12,000 ticks in at most 2 x 500 buckets of a power-of-two width
    assert len(first) == 2 * -(-len(log) // width)
    for name, values in expected.items():
        padded = np.full(-(-len(log) // width) * width, np.nan)
        padded[:len(log)] = values
        blocks = padded.reshape(-1, width)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN buckets
            low, high = np.nanmin(blocks, axis=1), np.nanmax(blocks, axis=1)
            kept = first[name].reshape(-1, 2)
            assert np.array_equal(np.nanmin(kept, axis=1), low, equal_nan=True), name
            assert np.array_equal(np.nanmax(kept, axis=1), high, equal_nan=True), name
    assert np.isnan(first["path_error"][first.t >= (9000 + width) * DT]).all()  # past the bucket it starts in
    with pytest.raises(ValueError, match="without the geometry of leg 0, 1"):
        path_error_figure(summarize(log, bins=500), legs, title="t")
