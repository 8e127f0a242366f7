"""Monte Carlo sweeps: the same runs on any executor, run k alone equal to row k, resume after a kill."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from maresim.campaign.sweep import PARTS_FOLDER, SweepPlan, run_sweep, sweep_run
from maresim.errors import InputError
from maresim.missions import PAPER_MISSIONS
from maresim.sim.mission_run import fly, summary_of

STATION = PAPER_MISSIONS / "station.toml"


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    outcome = run_sweep(SweepPlan(mission_path=STATION, runs=20, seed=11), out, jobs=2)
    return outcome, pq.read_table(out / "runs.parquet")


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
    run_sweep(SweepPlan(mission_path=STATION, runs=20, seed=11), tmp_path, scheduler="local")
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


def test_killed_sweep_resumes_to_the_same_table(tmp_path):
    runs, seed = 24, 3
    whole = tmp_path / "whole"
    run_sweep(SweepPlan(mission_path=STATION, runs=runs, seed=seed), whole, jobs=2)
    killed = tmp_path / "killed"
    script = textwrap.dedent(f"""
        from pathlib import Path
        from maresim.campaign.sweep import SweepPlan, run_sweep
        run_sweep(SweepPlan(mission_path=Path({str(STATION)!r}), runs={runs}, seed={seed}), Path({str(killed)!r}), jobs=1)
    """)
    process = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not list((killed / PARTS_FOLDER).glob("part-*.parquet")):
        time.sleep(0.05)
    process.kill()
    process.wait()
    assert not (killed / "runs.parquet").exists()  # killed before the end
    done = len(list((killed / PARTS_FOLDER).glob("part-*.parquet")))
    assert done >= 1
    outcome = run_sweep(SweepPlan(mission_path=STATION, runs=runs, seed=seed), killed, jobs=2, resume=True)
    assert outcome.computed < runs  # only the missing runs were flown
    assert pq.read_table(killed / "runs.parquet").equals(pq.read_table(whole / "runs.parquet"))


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
                        tmp_path / "out", jobs=2)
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
                                      "--out", str(tmp_path)])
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
    89 deg. With the depth loop giving way beyond 30 deg of pitch error it completes."""
    from maresim.campaign.dispersion import example_path
    from maresim.missions import DEFAULT_MISSION

    plan = SweepPlan(mission_path=DEFAULT_MISSION, runs=8, seed=4, dispersion_path=example_path())
    result = fly(sweep_run(plan, 5)[2])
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
    import maresim.sim.mission_run as mission_run
    from maresim.campaign.sweep import fly_run
    from maresim.mission.loading import load_mission

    def broken(loaded):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(mission_run, "fly", broken)
    plan = SweepPlan(mission_path=STATION, runs=2, seed=1)
    row, path = fly_run(plan, 1, load_mission(STATION), None)
    assert row["status"] == "failed" and path is None
    assert row["reason"].startswith("ZeroDivisionError: division by zero (at test_sweep.py:")
