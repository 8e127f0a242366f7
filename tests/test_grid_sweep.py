"""Grid campaigns (issue 14, part 4): a dispersion's grid parameters are flown as their Cartesian product,
--runs repeats per point, into the same runs.parquet, with envelope.png."""

from __future__ import annotations

import itertools
import json
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from maresim.campaign.dispersion import dispersion_from_dict
from maresim.campaign.sweep import MAX_RUNS, run_sweep, sweep_plan
from maresim.cli import app
from maresim.errors import InputError
from test_sweep import SHORT

GRID = """[parameters]
"current.speed" = { distribution = "grid", values = [0.0, 0.2] }
"current.direction_deg" = { distribution = "grid", low = 0.0, high = 180.0, count = 3 }
"start.x" = { distribution = "uniform", low = -1.0, high = 1.0 }
"""


def test_grid_sweep_flies_the_cartesian_product(tmp_path):
    """2 x 3 points x 2 repeats = 12 runs: each point of the product exactly twice, in row-major order (the
    last parameter fastest), the random parameter drawn per run.

    Planted: the grid point taken as index % points (repeats interleaved, each point's rows split) fails
    the order; draw() drawing the grid parameters (rng.choice over the values) fails the product counts;
    maresim run --sweep-run building its plan with --runs as the total (SweepPlan, not sweep_plan) fails the
    run alone.
    """
    dispersion = tmp_path / "grid.toml"
    dispersion.write_text(GRID)
    plan = sweep_plan(SHORT, 2, 5, dispersion)
    assert plan.runs == 12
    run_sweep(plan, tmp_path / "out", jobs=1)
    table = pq.read_table(tmp_path / "out" / "runs.parquet").to_pandas().sort_values("index")
    pairs = list(zip(table["dispersed.current.speed"], table["dispersed.current.direction_deg"]))
    expected = [point for point in itertools.product([0.0, 0.2], [0.0, 90.0, 180.0]) for _ in range(2)]
    assert pairs == expected
    assert table["dispersed.start.x"].nunique() == 12
    assert (tmp_path / "out" / "envelope.png").stat().st_size > 10_000
    # run 7 alone (maresim run --sweep-run 7 --runs 2: --runs per point, as the sweep's) flies its row's point
    result = CliRunner().invoke(app, ["run", str(SHORT), "--sweep-run", "7", "--runs", "2", "--seed", "5",
                                      "--disperse", str(dispersion), "--out", str(tmp_path / "alone"), "--no-plots"])
    assert result.exit_code == 0, result.output
    alone = json.loads((tmp_path / "alone" / "summary.json").read_text())["legs"][0]
    row = table[table["index"] == 7].iloc[0]
    assert alone["hold_rms"] == row["leg0.hold_rms"] and alone["time_to_proximity"] == row["leg0.time_to_proximity"]


def test_one_parameter_grid_draws_its_line(tmp_path):
    """One grid parameter: envelope.png is drawn too (a line with the spread of the repeats)."""
    dispersion = tmp_path / "line.toml"
    dispersion.write_text('[parameters]\n"current.speed" = { distribution = "grid", values = [0.0, 0.3] }\n'
                          '"start.y" = { distribution = "normal", mean = 0.0, std = 1.0 }\n')
    run_sweep(sweep_plan(SHORT, 2, 1, dispersion), tmp_path / "out", jobs=1)
    assert len(pq.read_table(tmp_path / "out" / "runs.parquet")) == 4
    assert (tmp_path / "out" / "envelope.png").stat().st_size > 10_000


@pytest.mark.parametrize("entry, message", [
    ('{ distribution = "grid" }', "a grid needs values = [...]"),
    ('{ distribution = "grid", values = [] }', "must list at least one value"),
    ('{ distribution = "grid", values = ["north"] }', "parameters.current.speed.values[0] = 'north': must be a number"),
    ('{ distribution = "grid", values = [0.1], low = 0.0 }', "low: not with values"),
    ('{ distribution = "grid", low = 0.3, high = 0.1, count = 3 }', "must be >= low = 0.3"),
    ('{ distribution = "grid", low = 0.0, high = 0.1, count = 0 }', "parameters.current.speed.count = 0: must be >= 1"),
    ('{ distribution = "grid", values = [0.1, -0.2] }', "values[1] = -0.2"),
    ('{ distribution = "grid", low = -0.2, high = 0.4, count = 1000 }', "parameters.current.speed.low = -0.2: must be in"),
])
def test_bad_grids_are_refused_with_their_key(entry, message):
    """Each refused with the file, the key and the value, once (a spaced grid partly out of range names its low or
    high, not each of its points: before, low = -0.2, count = 1000 gave 333 lines "grid point[i]", a key the file
    does not have). Planted: a grid without values accepted (it would fly no point), a negative speed on the grid."""
    with pytest.raises(InputError) as caught:
        dispersion_from_dict(tomllib.loads(f'[parameters]\n"current.speed" = {entry}\n'), "grid.toml")
    assert message in str(caught.value) and "grid.toml" in str(caught.value)
    assert len(caught.value.problems) == 1, caught.value.problems


def test_a_grid_above_the_run_limit_is_refused(tmp_path):
    """The product times --runs above MAX_RUNS is an InputError naming the file, the sizes and the limit."""
    dispersion = tmp_path / "huge.toml"
    dispersion.write_text('[parameters]\n"current.speed" = { distribution = "grid", low = 0.0, high = 0.4, '
                          'count = 1000 }\n"current.direction_deg" = { distribution = "grid", low = 0.0, '
                          'high = 359.0, count = 1000 }\n')
    with pytest.raises(InputError) as caught:
        sweep_plan(SHORT, 2, 0, dispersion)
    text = str(caught.value)
    assert "huge.toml" in text and "1000000 points" in text and "2000000 runs" in text and str(MAX_RUNS) in text


def test_envelope_cells_hold_their_own_points_runs():
    """_per_point (the numbers under envelope.png): on a 2 x 3 grid, cell (i, j) holds the mean, min and max of the
    runs at (a_i, b_j) only, NaN-aware, and NaN where no repeat has a value.

    Planted: the coordinates of the two grid parameters swapped (each cell then matches no run, all NaN), and a
    cell's runs matched on the first parameter only (the means mix the three b's)."""
    from maresim.campaign.summary import _per_point

    grid = (("a", (0.0, 1.0)), ("b", (10.0, 20.0, 30.0)))
    a = np.repeat([0.0, 1.0], 6)
    b = np.tile(np.repeat([10.0, 20.0, 30.0], 2), 2)
    values = 100.0 * a + b + np.tile([0.0, 2.0], 6)  # repeats at +0 and +2
    values[[4, 5]] = np.nan  # (0, 30): no repeat has a value
    values[7] = np.nan  # (1, 10): one repeat left
    mean, low, high = _per_point(values, [a, b], grid)
    expected = np.array([[11.0, 21.0, np.nan], [110.0, 121.0, 131.0]])
    np.testing.assert_array_equal(mean, expected)
    np.testing.assert_array_equal(low, [[10.0, 20.0, np.nan], [110.0, 120.0, 130.0]])
    np.testing.assert_array_equal(high, [[12.0, 22.0, np.nan], [110.0, 122.0, 132.0]])
