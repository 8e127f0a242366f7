"""Monte Carlo sweeps: the same runs on any executor, run k alone equal to row k, resume after a kill."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from maresim.campaign.sweep import PARTS_FOLDER, SweepPlan, run_sweep, sweep_run
from maresim.errors import InputError
from maresim.missions import PAPER_MISSIONS
from maresim.flight.mission_run import fly, summary_of

STATION = PAPER_MISSIONS / "station.toml"
DATA = Path(__file__).parent / "data"
#: A 60 s go-to-and-hold with two requirements: the cheap mission of the tests that need many sweeps.
SHORT = DATA / "sweep_short_station.toml"


@pytest.fixture(scope="module")
def local_sweep(station_sweep):
    """run_sweep(SweepPlan(STATION, runs=20, seed=11), jobs=2): (the outcome, runs.parquet), swept once a session
    (tests/conftest.py, shared with test_sweep_hostile.py)."""
    outcome, _ = station_sweep
    assert outcome.table_path == outcome.out_dir / "runs.parquet"
    return outcome, pq.read_table(outcome.out_dir / "runs.parquet")


def test_local_sweep_writes_one_row_per_run(local_sweep):
    outcome, table = local_sweep
    assert outcome.runs == 20 and outcome.failed == 0
    assert table.column("index").to_pylist() == list(range(20))
    assert len(set(table.column("seed").to_pylist())) == 20  # every run its own seed
    assert set(table.column("status").to_pylist()) == {"completed"}
    hold = np.asarray(table.column("leg0.hold_rms").to_pylist())
    assert np.all(hold < 0.15)  # the true-state hold of the station mission (0.03 m)
    assert (outcome.out_dir / "sweep.json").exists() and (outcome.out_dir / "paths.png").exists()


def test_dask_local_cluster_gives_the_same_table(local_sweep, tmp_path):
    run_sweep(SweepPlan(mission_path=STATION, runs=20, seed=11), tmp_path, scheduler="local", plots=False)
    assert pq.read_table(tmp_path / "runs.parquet").equals(local_sweep[1])


@pytest.mark.parametrize("index", [0, 13])
def test_run_alone_equals_its_row(local_sweep, index):
    plan = SweepPlan(mission_path=STATION, runs=20, seed=11)
    seed, values, loaded = sweep_run(plan, index)
    summary = summary_of(fly(loaded))
    row = local_sweep[1].slice(index, 1).to_pylist()[0]
    assert row["seed"] == seed and values == {}
    for name, value in summary["legs"][0].items():
        if isinstance(value, float):
            assert row[f"leg0.{name}"] == value


def test_a_run_outside_the_sweep_is_refused():
    with pytest.raises(InputError, match=r"sweep run = 20: must be in \[0, 19\] \(the sweep has 20 runs\)"):
        sweep_run(SweepPlan(mission_path=STATION, runs=20, seed=11), 20)


def test_an_existing_sweep_is_not_overwritten(local_sweep):
    with pytest.raises(InputError, match="already holds a sweep; use --resume"):
        run_sweep(SweepPlan(mission_path=STATION, runs=20, seed=11), local_sweep[0].out_dir, jobs=1)


def test_killed_sweep_resumes_to_the_same_table(local_sweep, tmp_path):
    """SIGKILL right after the first part is on disk (from the progress hook, no timing): the resume
    flies exactly the missing runs and gives the table of the whole sweep. Catches a resume that loses,
    repeats or reorders runs, and a part written before it is whole."""
    runs, seed = 20, 11  # the plan of local_sweep
    killed = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import os, signal
        from pathlib import Path
        from maresim.campaign.sweep import SweepPlan, run_sweep

        def kill_after_the_first_part(done, total):
            if done:
                os.kill(os.getpid(), signal.SIGKILL)

        run_sweep(SweepPlan(mission_path=Path({str(STATION)!r}), runs={runs}, seed={seed}), Path({str(killed)!r}),
                  jobs=1, progress=kill_after_the_first_part)
    """)
    process = subprocess.run([sys.executable, "-c", script], timeout=300)
    assert process.returncode == -9
    assert not (killed / "runs.parquet").exists()
    parts = list((killed / PARTS_FOLDER).glob("part-*.parquet"))
    assert len(parts) == 1
    first = pq.read_table(parts[0]).num_rows
    assert 1 <= first < runs
    outcome = run_sweep(SweepPlan(mission_path=STATION, runs=runs, seed=seed), killed, jobs=2, resume=True,
                        plots=False)
    assert outcome.computed == runs - first  # only the missing runs were flown
    assert pq.read_table(killed / "runs.parquet").equals(local_sweep[1])


def _station_with(tmp_path, extra: str):
    mission = tmp_path / "station.toml"
    mission.write_text(STATION.read_text().replace("[[legs]]", extra + "\n[[legs]]", 1))
    return mission


def test_runs_made_to_fail_are_recorded_with_their_reasons(tmp_path):
    mission = _station_with(tmp_path, '[safety]\non_fault = "abort"\n')
    dispersion = tmp_path / "dead.toml"
    dispersion.write_text('[parameters]\n"thrusters.port.efficiency" = { distribution = "choice", '
                          'values = [1.0, 0.0], weights = [0.5, 0.5] }\n')
    outcome = run_sweep(SweepPlan(mission_path=mission, runs=12, seed=2, dispersion_path=dispersion),
                        tmp_path / "out", jobs=2, plots=False)
    table = pq.read_table(tmp_path / "out" / "runs.parquet").to_pylist()
    dead = [row for row in table if row["dispersed.thrusters.port.efficiency"] == 0.0]
    alive = [row for row in table if row["dispersed.thrusters.port.efficiency"] == 1.0]
    assert outcome.runs == 12 and dead and alive
    assert all(row["status"] == "aborted" and "thruster fault" in row["reason"] for row in dead)
    assert all(row["status"] == "completed" and row["leg0.hold_rms"] < 0.15 for row in alive)
    summary = (tmp_path / "out" / "sweep.json").read_text()
    assert '"aborted": %d' % len(dead) in summary


def test_cli_sweep_run_alone_equals_its_row(local_sweep, tmp_path):
    import json

    from typer.testing import CliRunner

    from maresim.cli import app

    result = CliRunner().invoke(app, ["run", str(STATION), "--sweep-run", "3", "--runs", "20", "--seed", "11",
                                      "--out", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    alone = json.loads((tmp_path / "summary.json").read_text())["legs"][0]
    row = local_sweep[1].slice(3, 1).to_pylist()[0]
    assert alone["hold_rms"] == row["leg0.hold_rms"] and alone["time_to_proximity"] == row["leg0.time_to_proximity"]


def test_cli_refuses_an_invalid_dispersion_file(tmp_path):
    from typer.testing import CliRunner

    from maresim.cli import app

    dispersion = tmp_path / "bad.toml"
    dispersion.write_text('[parameters]\n"current.speed" = { distribution = "uniform", low = 0.5, high = 0.2 }\n')
    result = CliRunner().invoke(app, ["sweep", str(STATION), "--runs", "4", "--disperse", str(dispersion),
                                      "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert f"maresim: {dispersion}: parameters.current.speed.high = 0.2: must be >= low = 0.5" in result.output
    assert not (tmp_path / "out" / "runs.parquet").exists()


def test_the_run_that_pitched_away_now_completes(tmp_path):
    """Run 5 of 8 (seed 4) of the example dispersion on the tour: Z_wdot x1.27 and less heave damping made
    the Munk moment outgrow the pitch control while the depth loop asked for full heave, and pitch ran to
    89 deg. With the depth loop giving way beyond 30 deg of pitch error it completes. The dispersion is
    a pinned copy of the example, so that editing the example cannot silently change this regression."""
    from maresim.missions import DEFAULT_MISSION

    dispersion = DATA / "sweep_pitched_away.dispersion.toml"
    plan = SweepPlan(mission_path=DEFAULT_MISSION, runs=8, seed=4, dispersion_path=dispersion)
    _, values, loaded = sweep_run(plan, 5)
    assert values["plant.added_mass.Z_wdot"] == pytest.approx(1.27, abs=0.005)  # still the case that pitched away
    result = fly(loaded)
    assert result.status == "completed"
    assert np.degrees(np.abs(result.log["theta"])).max() < 40.0  # 32.7 deg


def test_a_run_passes_only_when_it_flew_its_legs_to_their_end():
    import pyarrow as pa

    from maresim.campaign.summary import flown_statuses, passes
    from maresim.mission.loading import load_mission

    station = load_mission(STATION)  # its only leg ends by time: time_limit means unfinished
    assert flown_statuses(station) == ("completed",)
    table = pa.table({"status": ["completed", "time_limit", "aborted", "completed"],
                      "leg0.hold_rms": [0.1, 0.1, 0.1, 2.0]})
    assert passes(table, {"hold_rms": 1.2}, flown_statuses(station)).tolist() == [True, False, False, False]
    assert passes(table, {}, ("completed", "time_limit")).tolist() == [True, True, False, True]


def test_an_unexpected_error_in_a_run_is_recorded_not_raised(monkeypatch):
    import maresim.flight.mission_run as mission_run
    from maresim.campaign.sweep import fly_run
    from maresim.mission.loading import load_mission

    def broken(loaded, **options):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(mission_run, "fly_streamed", broken)
    plan = SweepPlan(mission_path=STATION, runs=2, seed=1)
    row, path = fly_run(plan, 1, load_mission(STATION), None)
    assert row["status"] == "failed" and path is None
    assert row["reason"].startswith("ZeroDivisionError: division by zero (at test_sweep.py:")


# --- seeds and limits ------------------------------------------------------------------------------


@pytest.mark.parametrize("seed, runs", [(0, 1), (11, 20), (2**40 + 7, 1000)])
def test_run_k_takes_the_k_th_spawned_child_without_spawning_the_others(monkeypatch, seed, runs):
    """Run k's child is SeedSequence(seed).spawn(runs)[k] (the logs of every sweep stay as they were),
    and it is built without spawn(runs) (which made seeding O(N^2) over a sweep)."""
    from maresim.campaign.sweep import run_seed_sequence

    plan = SweepPlan(mission_path=STATION, runs=runs, seed=seed)
    spawned = np.random.SeedSequence(seed).spawn(runs)
    indices = sorted({0, runs // 2, runs - 1} | ({1} if runs > 1 else set()))
    expected = {k: (spawned[k].generate_state(4), spawned[k].spawn(1)[0].generate_state(4)) for k in indices}
    largest = []

    class Counting(np.random.SeedSequence):
        def spawn(self, n_children):
            largest.append(n_children)
            return super().spawn(n_children)

    monkeypatch.setattr(np.random, "SeedSequence", Counting)
    for k in indices:
        child = run_seed_sequence(plan, k)
        assert np.array_equal(child.generate_state(4), expected[k][0])
        assert np.array_equal(child.spawn(1)[0].generate_state(4), expected[k][1])  # the dispersion's generator
    assert max(largest) == 1  # only the dispersion's own child, never the whole sweep's


def test_cli_refuses_runs_above_the_limit_and_creates_nothing(tmp_path):
    """--runs beyond MAX_RUNS (or below 1) is one line and exit 2, before any folder exists (an unbounded
    --runs used to build the list of every index in memory)."""
    from typer.testing import CliRunner

    from maresim.campaign.sweep import MAX_RUNS
    from maresim.cli import app

    for runs in (MAX_RUNS + 1, 0):
        result = CliRunner().invoke(app, ["sweep", str(SHORT), "--runs", str(runs), "--out", str(tmp_path / "out")])
        assert result.exit_code == 2, result.output
        assert result.output.strip() == f"maresim: sweep: runs = {runs}: must be in [1, {MAX_RUNS}]"
        assert not (tmp_path / "out").exists()


# --- what runs.parquet says about each run ---------------------------------------------------------


def _requirements(mission: Path) -> dict[str, float]:
    import tomllib

    return tomllib.loads(mission.read_text())["requirements"]


def test_each_row_says_whether_it_passed_and_which_requirements_it_missed(tmp_path):
    """passed and failed_requirements follow the mission file's bounds for every leg, and an aborted run
    (dead thruster) never passes. Catches a missing column, a pass that ignores a requirement or the
    status, and a failed_requirements list that does not name what was missed."""
    mission = tmp_path / "short.toml"
    mission.write_text(SHORT.read_text().replace("[[legs]]", '[safety]\non_fault = "abort"\n\n[[legs]]', 1))
    dispersion = tmp_path / "mixed.toml"
    dispersion.write_text(
        '[parameters]\n'
        '"thrusters.port.efficiency" = { distribution = "choice", values = [1.0, 0.0], weights = [0.7, 0.3] }\n'
        '"current.speed" = { distribution = "choice", values = [0.1, 1.0] }\n')
    run_sweep(SweepPlan(mission_path=mission, runs=16, seed=5, dispersion_path=dispersion), tmp_path / "out", jobs=2)
    rows = pq.read_table(tmp_path / "out" / "runs.parquet").to_pylist()
    bounds = _requirements(SHORT)
    for row in rows:
        missed = [name for name, bound in bounds.items()
                  if not all(np.isfinite(row[column]) and row[column] <= bound
                             for column in row if column.startswith("leg") and column.endswith(f".{name}"))]
        assert row["failed_requirements"] == ",".join(missed)
        assert row["passed"] is (row["status"] == "completed" and not missed)
    assert {row["status"] for row in rows} == {"completed", "aborted"}
    assert any(row["passed"] for row in rows) and any(not row["passed"] and row["status"] == "completed"
                                                      for row in rows)
    assert not any(row["passed"] for row in rows if row["status"] == "aborted")
    summary = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert summary["pass_rate"] == pytest.approx(sum(row["passed"] for row in rows) / len(rows))


def test_the_documentation_names_every_column_of_runs_parquet(tmp_path):
    """Every column of a real runs.parquet is described in docs/campaigns.md by its form (the docs gave
    the dispersed columns without their dispersed. prefix)."""
    import re

    dispersion = tmp_path / "two.toml"
    dispersion.write_text('[parameters]\n"current.speed" = { distribution = "uniform", low = 0.0, high = 0.2 }\n'
                          '"plant.thrusters[0].max_force" = { distribution = "uniform", low = 0.9, high = 1.1 }\n')
    run_sweep(SweepPlan(mission_path=SHORT, runs=2, seed=1, dispersion_path=dispersion), tmp_path / "out", jobs=1,
              plots=False)
    columns = pq.read_table(tmp_path / "out" / "runs.parquet").column_names
    text = (Path(__file__).parents[1] / "docs" / "campaigns.md").read_text()
    results = text[text.index("## Results"):]
    forms = {re.sub(r"^leg\d+\.\w+$", "leg<i>.<figure>", re.sub(r"^dispersed\..+$", "dispersed.<path>", name))
             for name in columns}
    assert {"dispersed.<path>", "leg<i>.<figure>", "passed", "failed_requirements"} <= forms
    assert [form for form in sorted(forms) if f"`{form}`" not in results] == []


def test_pass_fail_plot_shows_every_requirement_against_every_dispersed_value(monkeypatch, tmp_path):
    """pass_fail.png has a panel for each requirement of the mission and each dispersed value, with the
    requirement's bound drawn (it showed only the first requirement)."""
    import pyarrow as pa
    from matplotlib.figure import Figure

    from maresim.campaign.summary import write_sweep_figures

    requirements = {"hold_rms": 1.2, "time_to_proximity": 90.0, "saturated_fraction": 0.1}
    table = pa.table({"index": [0, 1, 2], "status": ["completed"] * 3,
                      "dispersed.current.speed": [0.1, 0.2, 0.3], "dispersed.start.x": [-1.0, 0.0, 1.0],
                      "leg0.hold_rms": [0.5, 1.5, 0.9], "leg0.time_to_proximity": [80.0, 95.0, 85.0],
                      "leg0.saturated_fraction": [0.0, 0.05, 0.2], "leg1.hold_rms": [0.4, 0.3, 1.3]})
    drawn = []  # the figures, in the order their files are written
    save = Figure.savefig

    def keep(figure, file, **kwargs):
        drawn.append(figure)
        return save(figure, file, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    written = write_sweep_figures(table, requirements, np.array([True, False, False]), tmp_path)
    assert (tmp_path / "pass_fail.png") in written and (tmp_path / "pass_fail.png").stat().st_size > 0
    pass_fail = drawn[[path.name for path in written].index("pass_fail.png")]
    panels = {(axis.get_ylabel().split(" ")[0], axis.get_xlabel()): axis for axis in pass_fail.axes}
    for name, bound in requirements.items():
        for value in ("current.speed", "start.x"):
            lines = [line.get_ydata()[0] for line in panels[(name, value)].get_lines()]
            assert bound in lines
    assert len(pass_fail.axes) == len(requirements) * 2


def test_statistics_that_overflow_still_give_sweep_json_and_the_plots(tmp_path):
    """A dispersed value of +-1e300 (the squares of its spread overflow in std) crashed the end of the
    sweep ('Out of range float values are not JSON compliant'), so sweep.json and the plots were never
    written. Now every statistic is finite and exact: checked against the statistics module, which
    computes in exact fractions."""
    import math
    import statistics

    dispersion = tmp_path / "huge.toml"
    dispersion.write_text('[parameters]\n"current.direction_deg" = { distribution = "uniform", '
                          'low = -1e300, high = 1e300 }\n')
    run_sweep(SweepPlan(mission_path=SHORT, runs=6, seed=3, dispersion_path=dispersion), tmp_path / "out", jobs=1)
    values = pq.read_table(tmp_path / "out" / "runs.parquet").column("dispersed.current.direction_deg").to_pylist()
    assert max(abs(value) for value in values) > 1e299
    figures = json.loads((tmp_path / "out" / "sweep.json").read_text(),
                         parse_constant=lambda name: pytest.fail(f"sweep.json holds {name}"))
    stats = figures["statistics"]["dispersed.current.direction_deg"]
    assert stats["count"] == 6
    assert math.isclose(stats["mean"], statistics.fmean(values), rel_tol=1e-12, abs_tol=1e285)
    assert math.isclose(stats["std"], statistics.pstdev(values), rel_tol=1e-12)
    assert stats["min"] == min(values) and stats["max"] == max(values)
    assert all((tmp_path / "out" / name).stat().st_size > 0 for name in ("distributions.png", "pass_fail.png"))
