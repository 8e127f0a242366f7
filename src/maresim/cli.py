"""The command line: ``maresim demo`` and ``maresim bench``. Thin: parse, call the library, print."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from .errors import InputError, SimulationError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="maresim: simulation and control of the MARES autonomous underwater vehicle.")


def _fail(message: str, code: int) -> None:
    typer.echo(f"maresim: {message}", err=True)
    raise typer.Exit(code)


@app.command()
def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Folder for log.parquet and openloop.png."),
    vehicle: str = typer.Option("mares", help="A built-in vehicle name or a vehicle file."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
) -> None:
    """Fly the open-loop demonstration (thrust steps in surge, yaw and heave) and plot it."""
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
def bench(repeats: int = typer.Option(5, min=1, help="Repetitions; the best is reported.")) -> None:
    """Time the compiled plant and print the figures."""
    from .bench import run_benchmarks

    figures = run_benchmarks(repeats=repeats)
    typer.echo(f"machine: {figures['machine']}")
    typer.echo(f"numba cache warm before start: {'yes' if figures['cache_warm'] else 'no'}")
    typer.echo(f"compilation (or cache load): {figures['compile_or_load_seconds']:.2f} s")
    typer.echo(f"RK4 plant step, bare compiled loop: {figures['rk4_step_microseconds']:.3f} us   (target <= 2 us)")
    typer.echo(f"600 s open-loop run (60,000 steps, logged at 10 Hz): {figures['open_loop_600s_seconds'] * 1e3:.1f} ms"
               f"   (target <= 50 ms)")
    typer.echo(f"  = {figures['open_loop_step_microseconds']:.3f} us per step, "
               f"{figures['open_loop_real_time_factor']:,.0f} x real time")


if __name__ == "__main__":
    app()
