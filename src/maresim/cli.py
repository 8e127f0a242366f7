"""The command line: run, validate, sweep, reproduce, openloop and bench. Thin: parse, call the library,
print, and choose the exit status."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import typer

from .errors import InputError, SimulationError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="maresim: simulation and control of the MARES autonomous underwater vehicle.")


class _Stages:
    """A progress bar over the stages of a run, shown only on a terminal."""

    def __init__(self, labels: list[str]) -> None:
        self.labels = labels
        self.done = 0
        self.bar = None
        if sys.stderr.isatty():
            self.bar = typer.progressbar(length=len(labels), label=labels[0], file=sys.stderr, show_eta=False)
            self.bar.__enter__()
            self.bar.render_progress()

    def advance(self) -> None:
        self.done += 1
        if self.bar is not None:
            if self.done < len(self.labels):
                self.bar.label = self.labels[self.done]
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.update(len(self.labels) - self.done)
            self.bar.__exit__(None, None, None)
            self.bar = None


def _fail(message: str, code: int) -> None:
    typer.echo(f"maresim: {message}", err=True)
    raise typer.Exit(code)


@app.command()
def run(
    mission: Path = typer.Argument(None, help="A mission file (TOML); without one, the built-in tour."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>)."),
    seed: int = typer.Option(None, "--seed", help="Override the mission's seed (with --sweep-run: the sweep's seed)."),
    csv: bool = typer.Option(False, "--csv", help="Also write log.csv."),
    sweep_run: int = typer.Option(None, "--sweep-run", help="Fly run K of a sweep alone (with --runs, --seed, --disperse)."),
    runs: int = typer.Option(None, "--runs", help="With --sweep-run: the sweep's number of runs."),
    disperse: Path = typer.Option(None, "--disperse", help="With --sweep-run: the sweep's dispersion file."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
) -> None:
    """Fly a mission and write log.parquet, summary.json and the plots."""
    from .mission.loading import load_mission
    from .missions import DEFAULT_MISSION
    from .sim.mission_run import fly, write_figures, write_outputs, write_results

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING)
    try:
        if sweep_run is not None:
            from .campaign.sweep import SweepPlan, sweep_run as flown_alone

            if runs is None:
                raise InputError(["--sweep-run needs --runs (the sweep's number of runs)"])
            plan = SweepPlan(mission_path=mission or DEFAULT_MISSION, runs=runs, seed=seed or 0,
                             dispersion_path=disperse)
            _, _, loaded = flown_alone(plan, sweep_run)
        else:
            if runs is not None or disperse is not None:
                raise InputError(["--runs and --disperse belong to --sweep-run"])
            loaded = load_mission(mission or DEFAULT_MISSION, overrides={"seed": seed} if seed is not None else None)
    except InputError as exc:
        _fail(str(exc), 2)
    out_dir = out or Path("runs") / loaded.mission.name
    stages = _Stages(["flying", "writing the log and summary", "drawing the plots"])
    try:
        result = fly(loaded)
    except SimulationError as exc:
        stages.close()
        if exc.partial is not None:
            write_outputs(exc.partial, out_dir, plots=False)
            _fail(f"{exc}\nwhat was flown is in {out_dir}", 1)
        _fail(str(exc), 1)
    stages.advance()
    written = write_results(result, out_dir, csv=csv)
    stages.advance()
    written += write_figures(result, out_dir)
    stages.close()
    typer.echo(f"{loaded.mission.name}: {result.status} at t = {result.log.t[-1]:.1f} s; wrote {len(written)} files "
               f"into {out_dir}")
    for leg in result.legs:
        ended = "end condition met" if leg.end_condition_met else "not finished"
        typer.echo(f"  leg {leg.index} {leg.name!r}: {leg.start_time:.1f}-{leg.end_time:.1f} s, {ended}")
    if result.status == "aborted":
        _fail(result.message or "the mission was aborted by the supervisor", 3)


@app.command()
def sweep(
    mission: Path = typer.Argument(None, help="A mission file (TOML); without one, the built-in tour."),
    runs: int = typer.Option(..., "--runs", min=1, help="Number of runs."),
    seed: int = typer.Option(0, "--seed", min=0, help="The sweep's seed: run k uses SeedSequence(seed).spawn(runs)[k]."),
    disperse: Path = typer.Option(None, "--disperse", help="Dispersion file (TOML) of the dispersed parameters."),
    jobs: int = typer.Option(None, "--jobs", min=1, help="Local worker processes (default: every core)."),
    scheduler: str = typer.Option(None, "--scheduler", help="A Dask scheduler (tcp://HOST:PORT), or 'local' to start one."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>-sweep)."),
    resume: bool = typer.Option(False, "--resume", help="Complete an interrupted sweep: fly only the missing runs."),
) -> None:
    """Fly a Monte Carlo sweep; write runs.parquet, sweep.json and the plots."""
    from .campaign.sweep import SweepPlan, run_sweep
    from .mission.loading import load_mission
    from .missions import DEFAULT_MISSION

    path = mission or DEFAULT_MISSION
    try:
        plan = SweepPlan(mission_path=path, runs=runs, seed=seed, dispersion_path=disperse)
        out_dir = out or Path("runs") / f"{load_mission(path).mission.name}-sweep"
        bar = _SweepProgress(runs) if sys.stderr.isatty() else None
        outcome = run_sweep(plan, out_dir, jobs=jobs, scheduler=scheduler, resume=resume,
                            progress=bar.update if bar else None)
        if bar:
            bar.close()
    except InputError as exc:
        _fail(str(exc), 2)
    import json

    summary = json.loads((out_dir / "sweep.json").read_text())
    rate = summary["pass_rate"]
    typer.echo(f"{summary['mission']}: {outcome.runs} runs ({outcome.computed} flown now, {outcome.failed} failed) "
               f"into {out_dir}; status {summary['status']}; pass rate "
               f"{'n/a' if rate is None else f'{100 * rate:.1f} %'} against {summary['requirements'] or 'no requirements'}")


class _SweepProgress:
    """A progress bar with the rate and the time left, on a terminal only."""

    def __init__(self, runs: int) -> None:
        import time

        self.started = time.monotonic()
        self.shown = 0
        self.bar = typer.progressbar(length=runs, label="runs", file=sys.stderr, show_eta=True, show_pos=True)
        self.bar.__enter__()

    def update(self, done: int, total: int) -> None:
        import time

        elapsed = max(time.monotonic() - self.started, 1e-9)
        self.bar.label = f"runs ({done / elapsed:.1f}/s)"
        self.bar.update(done - self.shown)
        self.shown = done

    def close(self) -> None:
        self.bar.__exit__(None, None, None)


@app.command()
def openloop(
    out: Path = typer.Option(Path("runs/openloop"), "--out", help="Folder for log.parquet and openloop.png."),
    vehicle: str = typer.Option("mares", help="A built-in vehicle name or a vehicle file."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
) -> None:
    """Fly the plant open loop on thrust steps in surge, yaw and heave, and plot it."""
    from .demo import run_open_loop_demo

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING)
    try:
        result = run_open_loop_demo(out, vehicle=vehicle)
    except InputError as exc:
        _fail(str(exc), 2)
    except SimulationError as exc:
        _fail(str(exc), 1)
    x, y, z = result.final_position
    typer.echo(f"wrote {result.log_path} ({result.rows} rows) and {result.figure_path}")
    typer.echo(f"final position: x = {x:.2f} m, y = {y:.2f} m, depth = {z:.2f} m")


@app.command()
def validate(file: Path = typer.Argument(..., help="The mission file to check.")) -> None:
    """Check a mission file (types, ranges, vehicles) without running it."""
    from .mission.loading import load_mission

    try:
        loaded = load_mission(file)
    except InputError as exc:
        _fail(str(exc), 2)
    legs = len(loaded.mission.legs)
    typer.echo(f"{file}: valid ({legs} leg{'' if legs == 1 else 's'}, vehicle {loaded.vehicle.name})")


@app.command()
def reproduce(
    out: Path = typer.Option(Path("runs/reproduce"), "--out", help="Folder for report.html and the PNGs."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
) -> None:
    """Fly the paper's experiments (section IV) on the true state and with acoustic positioning; write
    report.html (self-contained) and the figures."""
    from .report.reproduce import reproduce as reproduce_experiments

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING)
    try:
        outcome = reproduce_experiments(out)
    except InputError as exc:
        _fail(str(exc), 2)
    except SimulationError as exc:
        _fail(str(exc), 1)
    typer.echo(f"wrote {outcome.report} and {len(outcome.figures)} figures into {outcome.out_dir} "
               f"({len(outcome.flights)} runs, {outcome.seconds:.1f} s)")
    typer.echo(f"  estimator in the loop: {'yes' if outcome.estimator_in_loop else 'no'}")
    if outcome.failures:
        _fail("runs stopped by the integrator (reported up to that point):\n  " + "\n  ".join(outcome.failures), 1)


@app.command()
def bench(
    repeats: int = typer.Option(5, min=1, help="Repetitions; the best is reported."),
    sweep_runs: int = typer.Option(0, min=0, help="Also time a sweep of this many runs of the default mission."),
    readme: Path = typer.Option(None, "--readme", help="Write the figures as the benchmark table of this README."),
) -> None:
    """Time the compiled plant, the closed loop, maresim run and (optionally) a sweep; print the figures."""
    from .bench import run_benchmarks, run_sweep_benchmark

    figures = run_benchmarks(repeats=repeats)
    typer.echo(f"machine: {figures['machine']}")
    typer.echo(f"numba cache warm before start: {'yes' if figures['cache_warm'] else 'no'}")
    typer.echo(f"compilation (or cache load): {figures['compile_or_load_seconds']:.2f} s")
    typer.echo(f"RK4 plant step, bare compiled loop: {figures['rk4_step_microseconds']:.3f} us   (target <= 2 us)")
    typer.echo(f"600 s open-loop run (60,000 steps, logged at 10 Hz): {figures['open_loop_600s_seconds'] * 1e3:.1f} ms"
               f"   (target <= 50 ms)")
    typer.echo(f"  = {figures['open_loop_step_microseconds']:.3f} us per step, "
               f"{figures['open_loop_real_time_factor']:,.0f} x real time")
    positioning = "acoustic positioning on" if figures["tour_positioning"] else "true state"
    typer.echo(f"closed loop, built-in tour ({figures['tour_simulated_seconds']:.0f} s at 100 Hz, {positioning}): "
               f"{figures['tour_closed_loop_seconds'] * 1e3:.0f} ms = {figures['tour_real_time_factor']:,.0f} x real time"
               f"   (target >= 5,000 x)")
    ratio = figures["tour_real_time_factor"] / figures["interpreted_real_time_factor"]
    typer.echo(f"  the same loop interpreted (numba off, plain numpy): {figures['interpreted_real_time_factor']:,.0f} x "
               f"real time; compiled / interpreted = {ratio:,.0f}")
    typer.echo(f"maresim run of the default mission, plots included: {figures['run_command_seconds']:.2f} s wall"
               f"   (target <= 3 s)")
    sweep = None
    if sweep_runs:
        sweep = run_sweep_benchmark(sweep_runs)
        typer.echo(f"sweep of {sweep_runs} runs of the default mission on {os.cpu_count()} cores: "
                   f"{sweep['sweep_seconds']:.1f} s wall ({sweep['sweep_seconds'] / sweep_runs * 1e3:.0f} ms per run); "
                   f"peak memory {sweep['sweep_peak_mib_main']:.0f} MiB main, {sweep['sweep_peak_mib_worker']:.0f} MiB "
                   f"largest worker   (targets: 1,000 runs <= 120 s, <= 1 GiB)")
    if readme is not None:
        import datetime

        from .bench import markdown_table, write_readme_table

        command = f"maresim bench --repeats {repeats}" + (f" --sweep-runs {sweep_runs}" if sweep_runs else "")
        write_readme_table(readme, markdown_table(figures, sweep, command, datetime.date.today().isoformat()))
        typer.echo(f"wrote the benchmark table into {readme}")


if __name__ == "__main__":
    app()
