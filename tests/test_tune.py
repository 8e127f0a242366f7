"""maresim tune: recovering detuned gains, resuming a stopped tuning, held-out seeds, bad input (issue 25).

The missions are a 60 m line approached from 10 m off (about 140 s of mission, 0.05 s a run), in a weak
dispersed current; a tuning here is 6-10 trials of 8-10 runs, one process."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

optuna = pytest.importorskip("optuna")

from maresim.campaign.sweep import run_sweep, sweep_plan  # noqa: E402
from maresim.campaign.tune import tune  # noqa: E402
from maresim.campaign.tune_space import LOG_SPAN, parse_free  # noqa: E402
from maresim.control.gains import load_gains  # noqa: E402
from maresim.model.vehicle_file import gains_path_for, resolve_vehicle_path  # noqa: E402

#: The shipped line gain, read from the vehicle's gains file itself.
SHIPPED_K_PD = tomllib.loads(gains_path_for(resolve_vehicle_path("mares")).read_text())["line"]["K_pd"]
MISSION = """\
name = "short-line"
vehicle = "mares"
seed = 1
max_time = 200.0
[start]
position = [0.0, 0.0, 2.0]
attitude_deg = [0.0, 0.0, 0.0]
[requirements]
cross_track_rms = 0.5
[[legs]]
name = "line"
vertical = {{ mode = "depth", depth = 2.0 }}
horizontal = {{ mode = "line", start = [0.0, 10.0], end = [60.0, 10.0], u = 0.5 }}
until = {{ arrived = true }}
{gains}"""
DISPERSION = """\
[parameters]
"current.speed" = { distribution = "uniform", low = 0.0, high = 0.1 }
"current.direction_deg" = { distribution = "uniform", low = 0.0, high = 360.0 }
"start.y" = { distribution = "normal", mean = 0.0, std = 1.0 }
"""


def _files(tmp_path: Path, k_pd: float | None) -> tuple[Path, Path]:
    gains = "" if k_pd is None else f"[gains.line]\nK_pd = {k_pd!r}\n"
    name = "shipped" if k_pd is None else f"kpd-{k_pd:.6g}"
    mission = tmp_path / f"{name}.toml"
    mission.write_text(MISSION.format(gains=gains))
    dispersion = tmp_path / "dispersion.toml"
    dispersion.write_text(DISPERSION)
    return mission, dispersion


def _worst_decile_of_sweep(tmp_path: Path, k_pd: float | None, runs: int, sweep_seed: int, name: str) -> float:
    """The worst decile of cross_track_rms over a sweep flown here, computed from its runs table (a run that did
    not complete its line counts as infinitely bad)."""
    mission, dispersion = _files(tmp_path, k_pd)
    run_sweep(sweep_plan(mission, runs, sweep_seed, dispersion), tmp_path / name, jobs=1, plots=False)
    table = pq.read_table(tmp_path / name / "runs.parquet")
    completed = np.asarray(table.column("status").to_pylist()) == "completed"
    figures = np.asarray(table.column("leg0.cross_track_rms").to_pylist(), dtype=float)
    values = np.sort(np.where(completed & np.isfinite(figures), figures, np.inf))
    return float(values[-math.ceil(runs / 10):].mean())


def _held_out_sweep_seed(seed: int) -> int:
    """Stream 1 of the tuning's seed, as docs/campaigns.md states it."""
    return int(np.random.SeedSequence(seed, spawn_key=(1,)).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _study_trials(out: Path):
    study = optuna.load_study(study_name="maresim-tune", storage=f"sqlite:///{out / 'study.db'}")
    return [(trial.number, trial.state.name, dict(trial.params), trial.value) for trial in study.trials]


@pytest.fixture(scope="module")
def detuned(tmp_path_factory):
    """A tuning of the line gain K_pd of a mission that flies it at a fifth of the shipped value."""
    folder = tmp_path_factory.mktemp("detuned")
    mission, dispersion = _files(folder, SHIPPED_K_PD / 5)
    result = tune(mission, free=["line.K_pd=0.01:1"], disperse=dispersion, out=folder / "tune", trials=10, runs=10,
                  seed=3, workers=1)
    return folder, result


def test_tuning_recovers_detuned_gains_to_within_20_percent_of_the_shipped_ones(detuned):
    """Planted: the objective's sign flipped (maximised): the tuning drives K_pd to its lower bound, its held-out
    runs no longer reach the end of the line in 200 s, and the figure flown here is infinite."""
    folder, result = detuned
    tuned = load_gains(folder / "tune" / "gains.toml")  # the complete gains file, loaded as a vehicle's gains
    held_seed = _held_out_sweep_seed(3)
    shipped = _worst_decile_of_sweep(folder, None, 10, held_seed, "check-shipped")
    flown = _worst_decile_of_sweep(folder, tuned.line.K_pd, 10, held_seed, "check-tuned")
    detuned_figure = _worst_decile_of_sweep(folder, SHIPPED_K_PD / 5, 10, held_seed, "check-detuned")
    assert flown <= 1.2 * shipped, (flown, shipped)
    assert detuned_figure > 2 * shipped  # the detuning is real: the test would pass without tuning otherwise
    # the report states the same held-out figures as the sweeps flown here
    assert result.held_out["worst_decile"]["cross_track_rms"] == pytest.approx(flown, rel=1e-9)
    assert result.shipped["worst_decile"]["cross_track_rms"] == pytest.approx(detuned_figure, rel=1e-9)
    assert result.best["line.K_pd"] == pytest.approx(tuned.line.K_pd, rel=1e-12)
    for path in ("gains.toml", "tune.json", "tune.png", "study.db"):
        assert (folder / "tune" / path).stat().st_size > 0


def test_the_held_out_seeds_are_disjoint_from_every_trials(detuned):
    """Read from the sweeps' own tables: every trial flew the same seeds (common random numbers), and the
    held-out runs (tuned and shipped, the same seeds) none of them. Planted: the held-out sweep seed equal to
    the tuning's (HELD_OUT_STREAM = TUNING_STREAM): the tuning refuses to conclude (shared seeds)."""
    folder, _ = detuned
    out = folder / "tune"
    trial_seeds = [set(pq.read_table(path, columns=["seed"]).column("seed").to_pylist())
                   for path in sorted((out / "trials").glob("trial-*/sweep/runs.parquet"))]
    assert len(trial_seeds) == 10 and all(seeds == trial_seeds[0] for seeds in trial_seeds)
    held = [set(pq.read_table(out / "held_out" / name / "sweep" / "runs.parquet", columns=["seed"])
                .column("seed").to_pylist()) for name in ("tuned", "shipped")]
    assert held[0] == held[1] and len(held[0]) == 10
    assert not held[0] & set().union(*trial_seeds)


def test_the_scale_rule():
    """Log scale where the bounds span a decade or more (above 0), linear otherwise, also in the study. Planted:
    the rule reversed (log below a decade): fails."""
    gains = load_gains(gains_path_for(resolve_vehicle_path("mares")))
    wide, narrow, zero = parse_free(["line.K_pd=0.01:1", "line.K_psi=0.2:0.9", "line.K_id=0:0.1"], gains)
    assert (wide.log, narrow.log, zero.log) == (True, False, False)
    assert LOG_SPAN == 10.0
    section = parse_free(["heading"], gains)
    assert [(gain.key, gain.log) for gain in section] == [("K_psi", True), ("max_r_ref", True)]
    assert section[0].low == pytest.approx(gains.heading.K_psi / 4) and section[0].high == pytest.approx(gains.heading.K_psi * 4)


def test_the_study_searches_the_wide_gain_on_a_log_scale(detuned):
    """Read from study.db. Planted: the scale rule reversed: fails."""
    folder, _ = detuned
    study = optuna.load_study(study_name="maresim-tune", storage=f"sqlite:///{folder / 'tune' / 'study.db'}")
    distribution = study.trials[1].distributions["line.K_pd"]
    assert distribution.log and (distribution.low, distribution.high) == (0.01, 1.0)


def test_a_stopped_tuning_resumes_to_the_same_trials_as_one_never_stopped(tmp_path):
    """Stopped after 3 trials (then trials=6 again), and stopped in the middle of trial 4's sweep (a progress hook
    raising), both reach the trials (gains and values) of an uninterrupted tuning, read from the studies. Planted:
    one sampler kept for every trial (its generator advances, and restarts on a resume): the gains differ; a trial
    left running marked failed instead of flown again: the trial numbers shift and the gains differ. Each of the
    four conclusions flies one held-out run (held_out_runs=1): what is compared is the trials and the best gains,
    which the held-out runs never feed (they are flown after the search, on seeds of their own)."""
    mission, dispersion = _files(tmp_path, SHIPPED_K_PD / 5)
    common = dict(free=["line.K_pd=0.01:1", "line.K_psi=0.2:0.9"], disperse=dispersion, runs=8, seed=5, workers=1,
                  held_out_runs=1)
    whole = tune(mission, out=tmp_path / "whole", trials=6, **common)
    tune(mission, out=tmp_path / "stopped", trials=3, **common)
    again = tune(mission, out=tmp_path / "stopped", trials=6, **common)

    class Stop(Exception):
        pass

    def stop(done, total, flying):
        if flying == 4:
            raise Stop

    with pytest.raises(Stop):
        tune(mission, out=tmp_path / "killed", trials=6, progress=stop, **common)
    assert [state for _, state, _, _ in _study_trials(tmp_path / "killed")][-1] == "RUNNING"
    resumed = tune(mission, out=tmp_path / "killed", trials=6, **common)
    reference = _study_trials(tmp_path / "whole")
    assert len(reference) == 6 and {state for _, state, _, _ in reference} == {"COMPLETE"}
    assert _study_trials(tmp_path / "stopped") == reference
    assert _study_trials(tmp_path / "killed") == reference
    assert again.best == whole.best == resumed.best


def _cli(*args: str):
    from typer.testing import CliRunner

    from maresim.cli import app

    return CliRunner().invoke(app, ["tune", *args])


@pytest.mark.parametrize("free, objective, expected", [
    ("line.K_px=0.1:1", None, "maresim: tune: --free line.K_px=0.1:1: 'K_px' is not a number of the gains file's "
                              "[line] (allowed: reference_speed, K_psi, K_pd, K_id, max_integral_term, "
                              "proximity_distance, approach_distance)"),
    ("lines.K_pd=0.1:1", None, "maresim: tune: --free lines.K_pd=0.1:1: unknown gains section 'lines' (allowed: "),
    ("line.K_psi=0.1:500", None, "maresim: tune: --free line.K_psi=0.1:500: high = 500.0 is outside the gains file's "
                                 "range: gains.line.K_psi = 500.0: must be at most 1 / loop.control_period = 100 1/s"),
    ("line.K_psi=0:0.5", None, "maresim: tune: --free line.K_psi=0:0.5: low = 0.0 is outside the gains file's range: "
                               "gains.line.K_psi = 0.0: "),
    ("loop.control_period=0.01:0.02", None, "maresim: tune: --free loop.control_period=0.01:0.02: "
                                            "loop.control_period cannot be tuned"),
    ("line.K_pd=0.01:1", "hold_rms:p90", "maresim: tune: --objective 'hold_rms:p90': no leg of the mission "
                                         "'short-line' reports hold_rms"),
    ("line.K_pd=0.01:1", "cross_track_rms:p50", "maresim: tune: --objective 'cross_track_rms:p50': the form is "
                                                "NAME:STAT with STAT one of p90, max, mean, decile"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, free, objective, expected):
    """The gains file's own ranges (rate gains at most 1 / control period, K_psi > 0) and the mission's legs
    decide; nothing flies (no study is created)."""
    mission, dispersion = _files(tmp_path, None)
    result = _cli(str(mission), "--free", free, "--disperse", str(dispersion), "--out", str(tmp_path / "out"),
                  *(("--objective", objective) if objective else ()))
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(expected), result.output
    assert not (tmp_path / "out" / "study.db").exists()


def test_a_folder_holding_another_plan_is_refused(detuned):
    """Planted: the plan check skipped: the study would mix trials of 9 runs with those of 10 (the call then flies)."""
    folder, _ = detuned
    mission, dispersion = _files(folder, SHIPPED_K_PD / 5)
    from maresim.errors import InputError

    with pytest.raises(InputError) as caught:
        tune(mission, free=["line.K_pd=0.01:1"], disperse=dispersion, out=folder / "tune", trials=10, runs=9, seed=3,
             held_out_runs=10, workers=1)
    assert caught.value.problems == ["runs: this tuning was started with 10, now 9"]


@pytest.mark.parametrize("mission, name", [("station", "station_weak_current"), ("station", "station_strong_current"),
                                           ("line", "line_model_error")])
def test_the_shipped_tuning_dispersions_fit_their_missions_and_commands(mission, name):
    """Each file's header command names gains and bounds the gains file accepts (parse_free refuses otherwise)."""
    import re

    from maresim.campaign.dispersion import check_against, example_path, load_dispersion
    from maresim.mission.loading import load_mission
    from maresim.missions import resolve_mission

    path = example_path().parent / f"{name}.dispersion.toml"
    loaded = load_mission(resolve_mission(f"paper/{mission}"))
    check_against(load_dispersion(path), loaded)
    free = re.findall(r"--free (\S+)", path.read_text())
    assert free and len(parse_free(free, loaded.gains)) == len(free)


def test_the_command_is_one_call_of_the_library(tmp_path):
    """maresim tune writes the four outputs and says the held-out figure; its gains.toml flies with --gains."""
    mission, dispersion = _files(tmp_path, SHIPPED_K_PD / 5)
    out = tmp_path / "out"
    result = _cli(str(mission), "--free", "line.K_pd=0.01:1", "--disperse", str(dispersion), "--trials", "2",
                  "--runs", "2", "--jobs", "1", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "on held-out seeds" in result.output and "shipped gains" in result.output
    assert {path.name for path in out.iterdir()} >= {"gains.toml", "tune.json", "tune.png", "study.db"}
    from typer.testing import CliRunner

    from maresim.cli import app

    flown = CliRunner().invoke(app, ["run", str(mission), "--gains", str(out / "gains.toml"), "--no-plots",
                                     "--out", str(tmp_path / "run")])
    assert flown.exit_code == 0, flown.output
    assert tomllib.loads((tmp_path / "run" / "mission.toml").read_text())["gains"]["line"]["K_pd"] == \
        load_gains(out / "gains.toml").line.K_pd
