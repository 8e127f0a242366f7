"""The command line: run, serve, export, validate, sweep, tune, reproduce, openloop, bench, compare, identify and trials
design. Thin: parse, call the library, print, and choose the exit status."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import NoReturn

import typer

from .errors import InputError, SimulationError
from .output_folder import OutputFolder, WriteError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="maresim: simulation and control of the MARES autonomous underwater vehicle.")


def _print_version(asked: bool) -> None:
    if asked:
        from . import __version__

        _echo(f"maresim {__version__}")
        raise typer.Exit()


@app.callback()
def _options(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                          help="Print maresim's version and exit.")) -> None:
    """maresim: simulation and control of the MARES autonomous underwater vehicle."""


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


def _shown(text: object) -> str:
    """``text`` safe to print: every character a terminal would act on or not show (escapes, newlines,
    bidi controls) written as its Python escape; a byte of a path that did not decode as ``\\xNN``."""
    return "".join(_escaped(character) if not character.isprintable() else character for character in str(text))


def _escaped(character: str) -> str:
    code = ord(character)
    if 0xDC80 <= code <= 0xDCFF:  # os.fsdecode's stand-in for an undecodable byte
        return f"\\x{code - 0xDC00:02x}"
    return repr(character)[1:-1]


def _message(error: str | BaseException) -> str:
    """The text of ``error`` for the terminal: an InputError keeps its layout (one problem a line), and
    whatever came from the user is escaped."""
    if isinstance(error, InputError):
        source = _shown(error.source) if error.source else None
        return str(InputError([_shown(problem) for problem in error.problems], source=source))
    return _shown(error)


def _silence(stream) -> None:
    """Point ``stream``'s descriptor at /dev/null: its reader went away, the command goes on quietly."""
    try:
        descriptor = stream.fileno()
    except (OSError, ValueError):  # a stream with no descriptor (a test's capture): nothing to point elsewhere
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, descriptor)
    finally:
        os.close(null)


#: The exit status of a command whose standard output could not be written (a full disk, an I/O error).
OUTPUT_FAILED = 1


def _echo(text: str, *, err: bool = False) -> None:
    """Print ``text``; a closed pipe (``maresim run | head -1``) or a stream closed from the start
    (``>&-``) silences the rest but changes nothing else: the files are written before anything is printed,
    and the exit status stays the command's. A standard output that fails otherwise (ENOSPC, EIO) is said in
    one line on stderr, and the command exits with OUTPUT_FAILED; a failing stderr is silenced."""
    stream = sys.stderr if err else sys.stdout
    if stream is None:  # closed before maresim started: nothing to print to
        return
    try:
        typer.echo(text, err=err)
    except BrokenPipeError:
        _silence(stream)
    except OSError as exc:
        _silence(stream)
        if not err:
            _output_failed(exc)


def _output_failed(exc: OSError) -> NoReturn:
    _echo(f"maresim: could not write the standard output: {_shown(exc.strerror or exc)}", err=True)
    raise typer.Exit(OUTPUT_FAILED)


def _fail(error: str | BaseException, code: int, *notes: str) -> NoReturn:
    """Print ``maresim: <error>`` (and ``notes``, a line each) on stderr, escaped, and exit with ``code``."""
    _echo("\n".join(["maresim: " + _message(error), *map(_shown, notes)]), err=True)
    raise typer.Exit(code)


def _import_figures() -> None:
    """Run in the figure worker as soon as it starts, so that importing matplotlib overlaps the flight."""
    import maresim.report.mission_figures  # noqa: F401


_WORKER_INPUTS: dict = {}


def _receive_figure_inputs(inputs: dict) -> None:
    _WORKER_INPUTS.clear()
    _WORKER_INPUTS.update(inputs)


def _draw_figure(name: str) -> bytes:
    from .report.mission_figures import render_mission_figure

    return render_mission_figure(name, **_WORKER_INPUTS)


def _figure_worker_start_method(threads: int) -> str:
    """How the figure worker is started: a fork where that is safe, else a fresh process.

    A fork shares this process's imports (numba, the mission's modules: 0.6 s a process). It is safe only while
    this process has no other thread (the worker only draws, it never compiles) and has not imported matplotlib:
    a font matplotlib has opened is read through a file offset that a fork shares, so two processes drawing at
    once read each other's glyphs ("failed to load glyph", "invalid outline": 16 errors in 15 s of drawing in
    both, measured). The CLI forks before it draws anything; a host that has drawn (a test session, a notebook)
    gets a forkserver (or spawned) worker.
    """
    import multiprocessing

    if sys.platform == "linux" and threads == 1 and "matplotlib" not in sys.modules:
        return "fork"
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


class _FigureWorker:
    """Draws a run's figures in one worker process and in this one, each taking the next figure left.

    The worker is started before the flight (a fork where _figure_worker_start_method finds that safe, else a
    forkserver or spawned process), so that its start-up overlaps the flight;
    the inputs are sent once, then one figure at a time, so that neither process waits for a figure queued to the other. What the worker cannot deliver (it did not
    start, it died) is drawn here: a figure is never lost. Not ``wanted`` (a run without figures), none is started.
    """

    def __init__(self, *, wanted: bool = True) -> None:
        self.wanted = wanted

    def __enter__(self) -> _FigureWorker:
        import multiprocessing
        import threading
        from concurrent.futures import ProcessPoolExecutor

        self.pool = None
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        if cores < 2 or not self.wanted:
            return self  # one core: a second process would only add its start-up
        method = _figure_worker_start_method(threading.active_count())
        from .processes import worker_start

        self.pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context(method), initializer=worker_start,
                                        initargs=(os.getpid(),))
        try:
            self.pool.submit(_import_figures)
        except Exception:  # no worker on this machine: everything is drawn here
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = None
        return self

    def __exit__(self, *exc_info) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def render(self, result) -> dict[str, bytes]:
        import threading

        from .report.mission_figures import figure_names, render_mission_figure
        from .flight.mission_run import figure_inputs

        inputs = figure_inputs(result)
        names = figure_names(inputs["log"], ranged=inputs["beacons"] is not None)
        left, sent, lock = list(names), {}, threading.Lock()

        def feed(_done=None) -> None:  # runs here first, then in the pool's thread as each figure comes back
            with lock:
                if not left or self.pool is None:
                    return
                try:
                    future = self.pool.submit(_draw_figure, left[0])
                except Exception:  # the pool broke or shut down: this process draws what is left
                    return
                sent[left.pop(0)] = future
            future.add_done_callback(feed)

        if self.pool is not None:
            try:
                self.pool.submit(_receive_figure_inputs, inputs)
            except Exception:
                pass
            feed()
        pngs = {}
        while True:
            with lock:
                if not left:
                    break
                name = left.pop()
            pngs[name] = render_mission_figure(name, **inputs)
        for name, future in list(sent.items()):
            try:
                pngs[name] = future.result()
            except Exception:  # the worker died or failed: draw it here (a real error shows again here)
                pngs[name] = render_mission_figure(name, **inputs)
        return {name: pngs[name] for name in names}


def with_live_port(args: list[str]) -> list[str]:
    """``args`` with the default port after a ``--live`` given without one (at the end, or before another option):
    ``--live [PORT]``, which typer's parser cannot say."""
    args = list(args)
    if "--live" not in args:  # the live module (and the flight under it) only for a live run
        return args
    from .link.live import DEFAULT_PORT

    for i in range(len(args) - 1, -1, -1):
        if args[i] == "--live" and (i + 1 == len(args) or args[i + 1].startswith("-")):
            args.insert(i + 1, str(DEFAULT_PORT))
    return args


def _live_port(live: str | None, rate: float | None) -> int | None:
    """``--live [PORT]``'s port (None without it), checked with ``--rate`` (maresim.link.live.check_live)."""
    if live is None:
        if rate is not None:
            raise InputError([f"--rate {rate:g}: belongs to --live (a run without it flies as fast as it can)"])
        return None
    from .link.live import check_live

    try:
        port = int(live)
    except ValueError:
        port = live
    check_live(port, 1.0 if rate is None else rate)
    return port


@app.command()
def run(
    mission: Path = typer.Argument(None, help="A mission file (TOML) or a shipped mission's name (maresim missions); "
                                              "without one, the built-in tour."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>)."),
    seed: int = typer.Option(None, "--seed", help="Override the mission's seed (with --sweep-run: the sweep's seed)."),
    csv: bool = typer.Option(False, "--csv", help="Also write log.csv."),
    gains: Path = typer.Option(None, "--gains", help="A TOML file of gains overrides (\\[line] K_pd = 0.2), over the mission's \\[gains]."),
    vehicle: str = typer.Option(None, "--vehicle", help="A vehicle file (or a built-in's name) flown instead of the "
                                                        "mission's; its gains: the <vehicle>.gains.toml beside it, else "
                                                        "the built-in vehicle's of its \\[vehicle] name."),
    sweep_run: int = typer.Option(None, "--sweep-run", help="Fly run K of a sweep alone (with --runs, --seed, --disperse)."),
    runs: int = typer.Option(None, "--runs", help="With --sweep-run: the sweep's number of runs."),
    disperse: Path = typer.Option(None, "--disperse", help="With --sweep-run: the sweep's dispersion file."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
    mcap: bool = typer.Option(False, "--mcap", help="Also write log.mcap for Foxglove (docs/foxglove.md)."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Draw the figures (--no-plots: none, every other "
                                                                "file the same; about 90 % of a short run's CPU)."),
    live: str = typer.Option(None, "--live", metavar="[PORT]",
                             help="Also serve the flight to Foxglove (ws://127.0.0.1:PORT, default 8765; 0: a port "
                                  "the OS chooses) while it flies, paced to real time (docs/foxglove.md)."),
    rate: float = typer.Option(None, "--rate", help="With --live: mission seconds per wall second (default 1)."),
) -> None:
    """Fly a mission and write log.parquet, the plots (unless --no-plots) and summary.json (last, with "complete")."""
    from .mission.loading import load_mission, overridden
    from .missions import DEFAULT_MISSION, resolve_mission
    from .report.mcap_export import require_foxglove, write_mcap
    from .flight.mission_run import fly_to_folder
    from .validation import read_toml

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING)
    try:
        live_port = _live_port(live, rate)
        if live_port is not None and sweep_run is not None:
            raise InputError(["--live does not combine with --sweep-run (fly the run alone, then open its log.mcap)"])
        mission = resolve_mission(mission) if mission is not None else None
        if mcap or live_port is not None:
            require_foxglove()
        if sweep_run is not None:
            from .campaign.sweep import sweep_plan, sweep_run as flown_alone

            if runs is None:
                raise InputError(["--sweep-run needs --runs (the sweep's number of runs)"])
            if gains is not None or vehicle is not None:
                option = "--gains" if gains is not None else "--vehicle"
                raise InputError([f"{option} does not combine with --sweep-run (a sweep flies the mission's own "
                                  f"[gains] and vehicle; put them there)"])
            plan = sweep_plan(mission or DEFAULT_MISSION, runs, seed or 0, disperse)
            _, dispersed, loaded = flown_alone(plan, sweep_run)
        else:
            if runs is not None or disperse is not None:
                raise InputError(["--runs and --disperse belong to --sweep-run"])
            dispersed = None
            loaded = load_mission(mission or DEFAULT_MISSION, overrides={"seed": seed} if seed is not None else None,
                                  vehicle=vehicle)
            if gains is not None:
                loaded = overridden(loaded, gains=read_toml(gains, kind="gains overrides file"),
                                    source=f"{loaded.path} with the gains of {gains}")
    except InputError as exc:
        _fail(exc, 2)
    out_dir = out or Path("runs") / loaded.mission.name
    _say_if_compiling(loaded)
    stages = _Stages([f"flying and writing the log, then {'the plots and ' if plots else ''}the summary"])
    try:
        with OutputFolder(out_dir) as folder, _FigureWorker(wanted=plots) as worker:
            try:
                if live_port is not None:
                    from .link.live import fly_live

                    def ready(port: int) -> None:
                        _echo(f"{_shown(loaded.mission.name)}: live in Foxglove at ws://127.0.0.1:{port} "
                              f"(x{rate or 1:g} real time)")

                    flown = fly_live(loaded, folder, port=live_port, rate=1.0 if rate is None else rate, csv=csv,
                                     plots=plots, render=worker.render, on_ready=ready)
                    result, written = flown.result, flown.written
                else:
                    result, written = fly_to_folder(loaded, folder, csv=csv, plots=plots, render=worker.render,
                                                    dispersed=dispersed)
            except SimulationError as exc:
                stages.close()
                if exc.partial is None:
                    _fail(exc, 1)
                _fail(exc, 1, f"what was flown is in {out_dir} (its summary.json says complete: false)")
            if mcap:
                written.append(write_mcap(result, folder))
    except InputError as exc:
        stages.close()
        _fail(exc, 2)
    except WriteError as exc:
        stages.close()
        _fail(exc, 1)
    stages.close()
    _echo(f"{_shown(loaded.mission.name)}: {result.status} at t = {result.duration:.1f} s; wrote {len(written)} "
          f"files into {_shown(out_dir)}")
    for leg in result.legs:
        ended = "end condition met" if leg.end_condition_met else "not finished"
        _echo(f"  leg {leg.index} {_shown(repr(leg.name))}: {leg.start_time:.1f}-{leg.end_time:.1f} s, {ended}")
    if result.status == "aborted":
        _fail(result.message or "the mission was aborted by the supervisor", 3)


@app.command()
def serve(
    mission: Path = typer.Argument(..., help="A mission file (or a shipped mission's name) with a leg whose external "
                                             "part has control = \"thrust\"."),
    imc: str = typer.Option(..., "--imc", help="plant: maresim is the physics of a DUNE vehicle (SetThrusterActuation "
                                               "in, SimulatedState out); vehicle: maresim's controllers fly, "
                                               "commanded as a DUNE vehicle (Desired*, PlanControl in; "
                                               "EstimatedState out)."),
    port: int = typer.Option(6100, "--port", help="UDP port to listen on (0: one the OS chooses)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    clock: str = typer.Option("lockstep", "--clock", help="lockstep (a set of the 4 thrusts advances a control "
                                                          "period), realtime or scaled."),
    rate: float = typer.Option(1.0, "--rate", help="With --clock scaled: mission seconds per wall second."),
    peer: list[str] = typer.Option([], "--peer", help="HOST:PORT also sent every message (repeatable), as DUNE's "
                                                      "static destinations."),
    latency: float = typer.Option(0.0, "--latency", help="Delay of every command (s)."),
    jitter: float = typer.Option(0.0, "--jitter", help="Extra delay, uniform in [0, jitter) s, from the mission's "
                                                        "seed."),
    deadman: float = typer.Option(None, "--deadman", help="Seconds without a command that abort the mission "
                                                          "(default 1 on a paced clock, none in lockstep)."),
    idle: float = typer.Option(10.0, "--idle", help="Wall seconds without a client message, after the first, that "
                                                    "end the serve."),
    wait: float = typer.Option(None, "--wait", help="Wall seconds to wait for a first client (default: for ever)."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>)."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Draw the figures at the end."),
    live: str = typer.Option(None, "--live", metavar="[PORT]",
                             help="Also show the served flight in Foxglove as it flies (ws://127.0.0.1:PORT, default "
                                  "8765; 0: a port the OS chooses)."),
) -> None:
    """Serve a mission over IMC (UDP) to a vehicle's own software (docs/sil.md); at the end (the run's, the client's
    silence, Ctrl-C) write the run folder as maresim run does, and serve.json."""
    from .link.imc_serve import serve_imc
    from .mission.loading import load_mission
    from .missions import resolve_mission

    def ready(address) -> None:
        _echo(f"{_shown(loaded.mission.name)}: IMC {imc} on udp://{address[0]}:{address[1]} ({clock} clock); "
              f"Ctrl-C ends it")

    def live_ready(live_port: int) -> None:
        _echo(f"{_shown(loaded.mission.name)}: live in Foxglove at ws://127.0.0.1:{live_port}")

    try:
        live_port = _live_port(live, None)
        loaded = load_mission(resolve_mission(mission))
        out_dir = out or Path("runs") / loaded.mission.name
        _say_if_compiling(loaded)
        with OutputFolder(out_dir) as folder:
            outcome = serve_imc(loaded, folder, mode=imc, on_ready=ready, plots=plots, host=host, port=port,
                                live_port=live_port, on_live=live_ready,
                                clock=clock, rate=rate, peers=peer, latency=latency, jitter=jitter,
                                deadman=deadman, idle=idle, wait=wait)
    except InputError as exc:
        _fail(exc, 2)
    except (SimulationError, WriteError) as exc:
        _fail(exc, 1)
    server, result = outcome.server, outcome.result
    counts = server.codec.counters
    if imc == "plant":
        consumed, refused = f"{counts.messages['SetThrusterActuation']} SetThrusterActuation", server.link.counters.garbage
    else:
        vehicle = server.commander.counters
        consumed = f"{sum(counts.messages.values())} IMC messages, {vehicle.plans} plans"
        refused = sum(vehicle.refused.values())
    _echo(f"{_shown(loaded.mission.name)}: {result.status} at t = {result.duration:.2f} s, the serve ended "
          f"({server.ended}); {consumed}, {sum(counts.garbage.values())} garbage datagrams, {refused} commands "
          f"refused; wrote {len(outcome.written)} files into {_shown(out_dir)}")
    if result.status == "aborted":
        _fail(result.message or "the mission was aborted by the supervisor", 3)


@app.command()
def export(
    run_dir: Path = typer.Argument(..., help="A run folder (what maresim run --out wrote)."),
    format: str = typer.Option("mcap", "--format", help="The format to write; allowed: mcap (RUN_DIR/log.mcap, "
                               "for Foxglove: docs/foxglove.md)."),
) -> None:
    """Write a run folder's log in another format beside it: --format mcap writes RUN_DIR/log.mcap."""
    from .report.mcap_export import export_run

    try:
        path = export_run(run_dir, format)
    except InputError as exc:
        _fail(exc, 2)
    except WriteError as exc:
        _fail(exc, 1)
    _echo(f"wrote {_shown(path)} ({path.stat().st_size:,} bytes)")


@app.command()
def sweep(
    mission: Path = typer.Argument(None, help="A mission file (TOML); without one, the built-in tour."),
    runs: int = typer.Option(..., "--runs", help="Number of runs (at most the limit in docs/campaigns.md)."),
    seed: int = typer.Option(0, "--seed", help="The sweep's seed: run k uses SeedSequence(seed).spawn(runs)\\[k]."),
    disperse: Path = typer.Option(None, "--disperse", help="Dispersion file (TOML) of the dispersed parameters."),
    jobs: int = typer.Option(None, "--jobs", help="Local worker processes (default: every core; at most 4 per core)."),
    scheduler: str = typer.Option(None, "--scheduler", help="A Dask scheduler (tcp://HOST:PORT), or 'local' to start one."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>-sweep)."),
    resume: bool = typer.Option(False, "--resume", help="Complete an interrupted sweep: fly only the missing runs."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Draw the plots (--no-plots: none, every other file "
                                                                "the same)."),
) -> None:
    """Fly a Monte Carlo sweep; write runs.parquet, sweep.json and the plots (unless --no-plots). SIGTERM stops it (exit 143),
    keeping what was written for --resume."""
    import json
    import signal
    import threading

    from .campaign.sweep import SUMMARY_FILE, SweepStopped, run_sweep, sweep_plan
    from .errors import MaresimError
    from .mission.loading import load_mission
    from .missions import DEFAULT_MISSION, resolve_mission

    def stop(signum, frame) -> NoReturn:  # raised where the sweep is; run_sweep then ends its workers
        raise SweepStopped(f"stopped by {signal.Signals(signum).name}")

    out_dir = out
    try:
        path = resolve_mission(mission) if mission is not None else DEFAULT_MISSION
        bar = _SweepProgress() if sys.stderr.isatty() else None
        handled = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, stop) if handled else None
        try:
            plan = sweep_plan(path, runs, seed, disperse)
            out_dir = out or Path("runs") / f"{load_mission(path).mission.name}-sweep"
            outcome = run_sweep(plan, out_dir, jobs=jobs, scheduler=scheduler, resume=resume,
                                progress=bar.update if bar else None, plots=plots)
        finally:
            if handled:
                signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
            if bar:
                bar.close()
    except InputError as exc:
        _fail(exc, 2)
    except SweepStopped as exc:
        _fail(f"sweep {exc}; the runs written so far are kept in {out_dir}: --resume flies the rest", 143)
    except MaresimError as exc:
        _fail(exc, 1)
    summary = json.loads((out_dir / SUMMARY_FILE).read_text())
    rate = summary["pass_rate"]
    _echo(f"{summary['mission']}: {outcome.runs} runs ({outcome.computed} flown now, {outcome.failed} failed) "
          f"into {out_dir}; status {summary['status']}; pass rate "
          f"{'n/a' if rate is None else f'{100 * rate:.1f} %'} against {summary['requirements'] or 'no requirements'}")


class _SweepProgress:
    """A progress bar over the runs still to fly, with the rate and the time left; on a terminal only."""

    def __init__(self) -> None:
        import time

        self.started = time.monotonic()
        self.shown = 0
        self.bar = None

    def update(self, done: int, total: int) -> None:
        import time

        if self.bar is None:  # the total is known at the first call: on --resume, only the missing runs
            self.bar = typer.progressbar(length=max(total, 1), label="runs", file=sys.stderr, show_eta=True,
                                         show_pos=True)
            self.bar.__enter__()
        elapsed = max(time.monotonic() - self.started, 1e-9)
        self.bar.label = f"runs ({done / elapsed:.1f}/s)"
        self.bar.update(done - self.shown)
        self.shown = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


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
        _fail(exc, 2)
    except (SimulationError, WriteError) as exc:
        _fail(exc, 1)
    x, y, z = result.final_position
    _echo(f"wrote {_shown(result.log_path)} ({result.rows} rows) and {_shown(result.figure_path)}")
    _echo(f"final position: x = {x:.2f} m, y = {y:.2f} m, depth = {z:.2f} m")


missions_app = typer.Typer(help="The missions shipped with maresim: list them, or copy them out for editing.",
                           invoke_without_command=True)
app.add_typer(missions_app, name="missions")


@missions_app.callback()
def missions(context: typer.Context) -> None:
    """List the shipped missions by name (maresim run NAME flies one)."""
    from .missions import shipped_missions

    if context.invoked_subcommand is None:
        for name, path in shipped_missions().items():
            _echo(f"{name:28s} {_shown(path)}")


@missions_app.command("copy")
def copy_missions(folder: Path = typer.Argument(..., help="Where to copy them (an empty or new folder).")) -> None:
    """Copy every shipped mission into FOLDER, keeping their layout."""
    from .missions import copy_missions as copy

    try:
        copied = copy(folder)
    except InputError as exc:
        _fail(exc, 2)
    except OSError as exc:
        _fail(f"{folder}: cannot copy the missions there: {exc.strerror or exc}", 1)
    _echo(f"copied {len(copied)} missions into {_shown(folder)}")


def _say_if_compiling(loaded) -> None:
    """Tell the user, before the flight of ``loaded``, that the kernels are about to be compiled (the first run of
    its kind only), and compile the closed loop it flies then, in two processes where the machine has two cores
    (maresim.sim.parallel_compile)."""
    from .compiled import COLD_COMPILE_SECONDS, is_cached
    from .flight.loop_inputs import loop_blocks_of
    from .sim.closed_loop import run_ticks_of
    from .sim.parallel_compile import compile_closed_loop

    optional = loop_blocks_of(loaded)
    if not is_cached(run_ticks_of(optional)):
        _echo(f"compiling maresim's kernels for this machine, once (about {COLD_COMPILE_SECONDS:.0f} s on a 2-core "
              f"machine; later runs load them in under a second) ...", err=True)
        try:
            compile_closed_loop(optional=optional)
        except InputError as exc:  # MARESIM_COMPILE_PROCESSES is not a number of processes
            _fail(exc, 2)


@app.command()
def validate(file: Path = typer.Argument(..., help="The mission file to check (or a shipped mission's name).")) -> None:
    """Check a mission file (types, ranges, vehicles) without running it."""
    from .mission.loading import load_mission
    from .missions import resolve_mission

    try:
        loaded = load_mission(resolve_mission(file))
    except InputError as exc:
        _fail(exc, 2)
    legs = len(loaded.mission.legs)
    _echo(f"{_shown(file)}: valid ({legs} leg{'' if legs == 1 else 's'}, vehicle {_shown(loaded.vehicle.name)})")


@app.command()
def reproduce(
    out: Path = typer.Option(Path("runs/reproduce"), "--out", help="Folder for report.html and the PNGs."),
    verbose: bool = typer.Option(False, "--verbose", help="Show the library's log messages."),
) -> None:
    """Fly the paper's experiments (section IV) on the true state and with acoustic positioning; write
    report.html (self-contained) and the figures."""
    from .reproduce import reproduce as reproduce_experiments

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING)
    try:
        outcome = reproduce_experiments(out)
    except InputError as exc:
        _fail(exc, 2)
    except (SimulationError, WriteError) as exc:
        _fail(exc, 1)
    _echo(f"wrote {_shown(outcome.report)} and {len(outcome.figures)} figures into {_shown(outcome.out_dir)} "
          f"({len(outcome.flights)} runs, {outcome.seconds:.1f} s)")
    _echo(f"  estimator in the loop: {'yes' if outcome.estimator_in_loop else 'no'}")
    if outcome.failures:
        _fail("runs stopped by the integrator (reported up to that point):", 1,
              *(f"  {failure}" for failure in outcome.failures))


@app.command()
def bench(
    repeats: int = typer.Option(5, min=1, help="Repetitions; the best is reported."),
    sweep_runs: int = typer.Option(0, min=0, help="Also time a sweep of this many runs of the default mission."),
    readme: Path = typer.Option(None, "--readme", help="Write the figures as the benchmark table of this README "
                                "(the cold compile included)."),
    cold: bool = typer.Option(False, "--cold", help="Also time the cold compile: import and fly the tour once in a "
                              "fresh process with an empty numba cache (about a minute)."),
    endurance: bool = typer.Option(False, "--endurance", help="Also time maresim run of 600 s to 10 h missions and a "
                                   "sweep of 20 ten-hour runs (about three minutes)."),
    identify: bool = typer.Option(False, "--identify", help="Also time maresim identify of 8 coefficients from 10 "
                                  "minutes of trials at 50 Hz (about a minute)."),
) -> None:
    """Time the compiled plant, the closed loop, maresim run and (optionally) the cold compile and a sweep;
    print the figures."""
    from .bench import ENDURANCE_SECONDS, run_benchmarks, run_endurance_benchmarks, run_sweep_benchmark

    cold = cold or readme is not None
    endurance = endurance or readme is not None
    figures = run_benchmarks(repeats=repeats, cold=cold)
    _echo(f"machine: {figures['machine']}")
    _echo(f"numba cache warm before start: {'yes' if figures['cache_warm'] else 'no'}")
    _echo(f"compilation (or cache load): {figures['compile_or_load_seconds']:.2f} s")
    _echo(f"RK4 plant step, bare compiled loop: {figures['rk4_step_microseconds']:.3f} us   (target <= 2 us)")
    _echo(f"600 s open-loop run (60,000 steps, logged at 10 Hz): {figures['open_loop_600s_seconds'] * 1e3:.1f} ms"
               f"   (target <= 50 ms)")
    _echo(f"  = {figures['open_loop_step_microseconds']:.3f} us per step, "
               f"{figures['open_loop_real_time_factor']:,.0f} x real time")
    positioning = "acoustic positioning on" if figures["tour_positioning"] else "true state"
    _echo(f"closed loop, built-in tour ({figures['tour_simulated_seconds']:.0f} s at 100 Hz, {positioning}): "
               f"{figures['tour_closed_loop_seconds'] * 1e3:.0f} ms = {figures['tour_real_time_factor']:,.0f} x real time"
               f"   (target >= 5,000 x)")
    _echo(f"  the same run stepped from Python (Simulation: state, set_references, step each tick): "
               f"{figures['step_loop_real_time_factor']:,.0f} x real time   (target >= 2,000 x)")
    _echo(f"  the same tour on LBL ranges (3 beacons, 2 s cycles, 5 % of replies lost and 5 % reflected): "
          f"{figures['lbl_tour_real_time_factor']:,.0f} x real time   (target >= 5,000 x)")
    ratio = figures["tour_real_time_factor"] / figures["interpreted_real_time_factor"]
    _echo(f"  the same loop interpreted (numba off, plain numpy): {figures['interpreted_real_time_factor']:,.0f} x "
               f"real time; compiled / interpreted = {ratio:,.0f}")
    _echo(f"maresim run of the default mission, plots included: {figures['run_command_seconds']:.2f} s wall"
               f"   (target <= 2 s)")
    if "vertical_waves_real_time_factor" in figures:
        _echo(f"compiled loop, paper depth experiment at 100 Hz: calm {figures['vertical_calm_real_time_factor']:,.0f} x, "
              f"in waves (64 components) {figures['vertical_waves_real_time_factor']:,.0f} x real time"
              f"   (target >= 3,000 x)")
    if cold:
        _echo(f"cold compile (first run, empty cache: import maresim, fly the tour once): "
                   f"{figures['cold_compile_seconds']:.1f} s wall   (target <= 20 % above before)")
    sweep = None
    if sweep_runs:
        sweep = run_sweep_benchmark(sweep_runs)
        _echo(f"sweep of {sweep_runs} runs of the default mission on {os.cpu_count()} cores: "
                   f"{sweep['sweep_seconds']:.1f} s wall ({sweep['sweep_seconds'] / sweep_runs * 1e3:.0f} ms per run); "
                   f"peak memory {sweep['sweep_peak_mib_main']:.0f} MiB main, {sweep['sweep_peak_mib_worker']:.0f} MiB "
                   f"largest worker   (targets: 1,000 runs <= 120 s, <= 1 GiB)")
    if endurance:
        figures.update(run_endurance_benchmarks())
        for seconds in map(round, ENDURANCE_SECONDS):
            _echo(f"maresim run of the endurance mission, {seconds:,} s on the true state: "
                       f"{figures[f'endurance_{seconds}_seconds']:.2f} s wall, peak RSS "
                       f"{figures[f'endurance_{seconds}_peak_mib']:.0f} MiB, "
                       f"log {figures[f'endurance_{seconds}_log_mb']:.0f} MB")
        _echo(f"  marginal end-to-end speed (6,000 s run minus 600 s run): "
                   f"{figures['endurance_marginal_real_time_factor']:,.0f} x real time   (target >= 5,000 x)")
        _echo(f"  the same on acoustic positioning: "
                   f"{figures['endurance_positioning_marginal_real_time_factor']:,.0f} x real time   (target >= 5,000 x)")
        _echo(f"sweep of {figures['endurance_sweep_runs']:.0f} ten-hour runs: "
                   f"{figures['endurance_sweep_seconds']:.0f} s wall, peak RSS {figures['endurance_sweep_peak_mib_worker']:.0f} MiB largest worker   "
                   f"(target <= 500 MB)")
    if identify:
        from .bench import IDENTIFY_FREE, identify_benchmark

        found = identify_benchmark()
        _echo(f"maresim identify of {len(IDENTIFY_FREE)} coefficients from {found['identify_trial_seconds']:.0f} s of "
              f"trials at 50 Hz ({found['identify_samples']:,.0f} samples): {found['identify_seconds']:.1f} s wall, "
              f"{found['identify_cpu_seconds']:.1f} s CPU, {found['identify_replays']:.0f} replays   (target <= 60 s "
              f"on 2 cores); largest error {found['identify_largest_error']:.1%}, "
              f"{found['identify_flagged']:.0f} flagged")
    if readme is not None:
        import datetime

        from .bench import markdown_table, write_readme_table

        command = (f"maresim bench --repeats {repeats} --cold --endurance"
                   + (f" --sweep-runs {sweep_runs}" if sweep_runs else ""))
        write_readme_table(readme, markdown_table(figures, sweep, command, datetime.date.today().isoformat()))
        _echo(f"wrote the benchmark table into {readme}")


def _current_option(current: str | None) -> tuple[float, float, float] | None:
    """The constant current of --current X,Y,Z (m/s, north, east, down), or None (estimated) where not given."""
    if current is None:
        return None
    try:
        given = tuple(float(part) for part in current.split(","))
    except ValueError:
        given = ()
    if len(given) != 3:
        raise InputError([f"--current = {current!r}: expected three numbers X,Y,Z in m/s (north, east, down), "
                          f"e.g. 0.1,-0.2,0"])
    return given


@app.command("compare")
def compare_trials(
    trials: list[Path] = typer.Argument(..., help="The trials' logs: maresim run folders or logs, CSV or Parquet "
                                                  "files (with --columns), IMC logs (Data.lsf)."),
    vehicle: str = typer.Option(..., "--vehicle", help="The vehicle compared: a built-in name or a vehicle file."),
    columns: Path = typer.Option(None, "--columns", help="A column map (TOML) for the logs (docs/trials.md)."),
    window: float = typer.Option(20.0, "--window", help="Restart from the measured state every S seconds."),
    current: str = typer.Option(None, "--current", help="A constant current X,Y,Z (m/s, north, east, down); "
                                                        "default: estimated from each trial's x, y."),
    out: Path = typer.Option(Path("runs/compare"), "--out", help="Folder for compare.json and compare.png."),
) -> None:
    """Replay each trial's logged thrust through the vehicle (multiple shooting from the measured state) and
    write the fit of every channel (compare.json) and the overlay (compare.png)."""
    from .trials.comparison import ALL_TRIALS, compare

    try:
        given = _current_option(current)
        comparison = compare(trials, vehicle, window=window, current=given, columns=columns)
        written = comparison.save(out)
    except InputError as exc:
        _fail(exc, 2)
    except (SimulationError, WriteError) as exc:
        _fail(exc, 1)
    units = comparison.figures.attrs["units"]
    shown = comparison.figures if len(comparison.problem.trials) > 1 else \
        comparison.figures[comparison.figures["trial"] != ALL_TRIALS]
    width = max(len(str(name)) for name in shown["trial"])
    _echo(f"{'trial':{width}s}  channel  {'rmse':>18s}  {'fit %':>8s}  samples")
    for row in shown.itertuples():
        fit = f"{row.fit_percent:8.2f}" if row.fit_percent == row.fit_percent else f"{'-':>8s}"
        _echo(f"{_shown(row.trial):{width}s}  {row.channel:7s}  {row.rmse:12.4g} {units[row.channel]:5s}  {fit}  "
              f"{row.samples}")
    problem = comparison.problem
    for name in problem.trials:
        x, y, z = comparison.current[name]
        how = "estimated" if problem.current is None else "given"
        lacking = f"; not measured (start at 0): {', '.join(problem.missing[name])}" if problem.missing[name] else ""
        _echo(f"{_shown(name)}: {problem.thrust_source[name]} thrust, {len(problem.window_starts[name])} windows of "
              f"{problem.window:g} s, current {how} ({x:.3f}, {y:.3f}, {z:.3f}) m/s{lacking}")
    for message in comparison.stopped:
        _echo(f"stopped: {message}", err=True)
    _echo(f"wrote {', '.join(path.name for path in written)} into {_shown(out)}")


@app.command("identify")
def identify_coefficients(
    trials: list[Path] = typer.Argument(..., help="The trials' logs: maresim run folders or logs, CSV or Parquet "
                                                  "files (with --columns), IMC logs (Data.lsf)."),
    vehicle: str = typer.Option(..., "--vehicle", help="The initial vehicle: a built-in name or a vehicle file."),
    free: str = typer.Option(..., "--free", help="The coefficients to identify, comma-separated, by the vehicle "
                                                 "file's keys: X_u,X_uu,... or damping.linear.X_u, net_buoyancy, z_g, "
                                                 "thrust_gain.horizontal, thrust_gain.vertical (docs/trials.md)."),
    columns: Path = typer.Option(None, "--columns", help="A column map (TOML) for the logs (docs/trials.md)."),
    window: float = typer.Option(2.0, "--window", help="Multiple-shooting windows of S seconds (each one's start "
                                                      "state fitted)."),
    current: str = typer.Option(None, "--current", help="A constant current X,Y,Z (m/s, north, east, down); "
                                                        "default: estimated from each trial's x, y."),
    out: Path = typer.Option(Path("runs/identify"), "--out", help="Folder for vehicle.toml, identify.json and "
                                                                  "identify.png."),
) -> None:
    """Identify the free coefficients of the vehicle from the trials (equation error, then output error by
    multiple shooting), with their 95 % intervals and what the trials cannot determine; write the identified
    vehicle file, identify.json and identify.png."""
    from .trials.identification import identify

    try:
        given = _current_option(current)
        names = [name.strip() for name in free.split(",") if name.strip()]
        found = identify(trials, vehicle, names, window=window, columns=columns, current=given)
        written = found.save(out)
    except InputError as exc:
        _fail(exc, 2)
    except (SimulationError, WriteError) as exc:
        _fail(exc, 1)
    frame = found.parameters
    width = max(len(name) for name in frame.index)
    _echo(f"{'parameter':{width}s}  {'initial':>11s}  {'estimate':>11s}  {'95 % interval':>25s}  unit")
    for name, row in frame.iterrows():
        flag = "  FLAGGED" if row.flagged else ""
        _echo(f"{name:{width}s}  {row.initial:11.5g}  {row.estimate:11.5g}  "
              f"[{row.ci95_low:11.5g}, {row.ci95_high:11.5g}]  {row.unit}{flag}")
    for group in found.flagged:
        combos = "; ".join(f"{item['combination']} = {item['estimate']:.4g} +- {item['std']:.2g}"
                           for item in group["determined"]) or "no combination of them"
        _echo(f"flagged {', '.join(group['parameters'])}: {group['why']}; the trials determine {combos}")
    _echo(f"condition number of the normalised information matrix: {found.condition:.3g}")
    _echo(f"wrote {', '.join(_shown(path) for path in written)} ({found.seconds:.1f} s, {found.evaluations} replays)")


trials_app = typer.Typer(help="Sea trials: the manoeuvres worth flying to identify a vehicle (docs/trials.md).",
                         no_args_is_help=True)
app.add_typer(trials_app, name="trials")


@trials_app.command("design")
def trials_design(
    out: Path = typer.Option(..., "--out", help="Folder for the mission files, design.json and README.md."),
    vehicle: str = typer.Option("mares", "--vehicle", help="A built-in vehicle name or a vehicle file."),
) -> None:
    """Write the manoeuvre missions that make VEHICLE's coefficients identifiable (surge steps, yaw zig-zag,
    hovering heave and pitch steps, heave at speed), each with what it identifies and how long it takes."""
    from .trials.design import DESIGN_JSON, design_trials

    try:
        designs = design_trials(vehicle, out)
    except InputError as exc:
        _fail(exc, 2)
    for design in designs:
        _echo(f"{_shown(out / (design.name + '.toml'))}: {design.duration:.0f} s, identifies "
              f"{', '.join(design.identifies)}")
    total = sum(design.duration for design in designs)
    _echo(f"wrote {len(designs)} trials ({total:.0f} s in all) and {DESIGN_JSON} into {_shown(out)}")


@app.command()
def tune(
    mission: Path = typer.Argument(..., help="A mission file (TOML) or a shipped mission's name."),
    free: list[str] = typer.Option(..., "--free", help="A gain to tune, section.key=low:high (line.K_pd=0.02:0.5), "
                                                       "or a section's name (each of its gains from a quarter to four "
                                                       "times its value); repeat it, or separate them by commas."),
    disperse: Path = typer.Option(None, "--disperse", help="Dispersion file (TOML): the conditions to tune over."),
    objective: str = typer.Option(None, "--objective", help="'requirements' (default: the worst decile of the runs' "
                                                            "requirement figures over their bounds), or NAME:STAT "
                                                            "(cross_track_rms:p90; STAT p90, max, mean or decile)."),
    trials: int = typer.Option(30, "--trials", help="Trials in all (a tuning resumed in --out flies the rest)."),
    runs: int = typer.Option(20, "--runs", help="Runs per trial (the same seeds for every trial)."),
    held_out_runs: int = typer.Option(None, "--held-out-runs", help="Runs on fresh seeds judging the best gains "
                                                                     "(default: --runs)."),
    out: Path = typer.Option(None, "--out", help="Output folder (default: runs/<mission name>-tune)."),
    seed: int = typer.Option(0, "--seed", help="The tuning's seed: the trials', held-out and sampler's seeds."),
    effort_weight: float = typer.Option(0.1, "--effort-weight", help="Weight of the effort term (the mean thrust "
                                                                      "effort, RMS thrust over the limits)."),
    jobs: int = typer.Option(None, "--jobs", help="Local worker processes of each trial's sweep (default: every core)."),
    scheduler: str = typer.Option(None, "--scheduler", help="A Dask scheduler (tcp://HOST:PORT), or 'local'."),
) -> None:
    """Tune gains against the mission's requirements over a Monte Carlo campaign (optuna, CMA-ES); write
    gains.toml, tune.json, tune.png and study.db (a tuning stopped, SIGTERM exits 143, resumes in the same --out)."""
    import signal
    import threading

    from .campaign.tune import TuneStopped, tune as tune_gains
    from .errors import MaresimError
    from .mission.loading import load_mission
    from .missions import resolve_mission

    def stop(signum, frame) -> NoReturn:
        raise TuneStopped(f"stopped by {signal.Signals(signum).name}")

    def report(done: int, total: int, flying: int | None) -> None:
        if flying is not None:
            _echo(f"trial {flying} ({done} of {total} done)", err=True)

    out_dir = out
    try:
        path = resolve_mission(mission)
        out_dir = out or Path("runs") / f"{load_mission(path).mission.name}-tune"
        handled = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, stop) if handled else None
        try:
            result = tune_gains(path, free=free, out=out_dir, disperse=disperse, objective=objective, trials=trials,
                                runs=runs, seed=seed, effort_weight=effort_weight, workers=jobs, scheduler=scheduler,
                                held_out_runs=held_out_runs, progress=report)
        finally:
            if handled:
                signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
    except InputError as exc:
        _fail(exc, 2)
    except TuneStopped as exc:
        _fail(f"tuning {exc}; the trials so far are kept in {out_dir}/study.db: the same command resumes it", 143)
    except MaresimError as exc:
        _fail(exc, 1)
    best = ", ".join(f"{name} = {value:.4g}" for name, value in result.best.items())
    gap = result.record["gap"]["relative"]
    _echo(f"best of {result.trials['complete']} trials: {best}; objective {result.objective}: "
          f"{result.tuning['value']:.4g} on the tuning seeds, {result.held_out['value']:.4g} on held-out seeds "
          f"(gap {'n/a' if gap is None else f'{100 * gap:+.1f} %'}), shipped gains {result.shipped['value']:.4g}")
    _echo(f"wrote gains.toml, tune.json, tune.png and study.db into {_shown(out_dir)} ({result.wall_time:.0f} s)")


def main() -> None:
    """The ``maresim`` command: the app, then an exit without the interpreter's teardown of numba and LLVM
    (0.3 s of a 2.7 s run): by then every file is written and closed, the workers are joined, and the log
    handlers and standard streams are flushed here. An unexpected exception keeps its traceback."""
    try:
        app(args=with_live_port(sys.argv[1:]))
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:  # None: closed before maresim started (>&-)
                stream.flush()
        except (BrokenPipeError, ValueError):  # a reader that went away (maresim ... | head), a closed stream
            pass
        except OSError as exc:  # a full disk: said once on stderr (unless it is stderr that failed)
            if stream is sys.stdout:
                try:
                    _output_failed(exc)
                except typer.Exit:
                    code = code or OUTPUT_FAILED
    os._exit(code)


if __name__ == "__main__":
    main()
