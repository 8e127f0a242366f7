"""Benchmarks of the compiled plant: figures to print, never assertions (machines are noisy).

``run_benchmarks`` measures the compilation (or cache load) time, microseconds per RK4 plant step in
a bare compiled loop, the wall time of a 600 s open-loop run at the default step, logged at the
default control period, and the closed loop of the built-in tour mission (controllers at 100 Hz).
Opt-in (``cold=True``, ``maresim bench --cold``): the cold compile, importing maresim and flying the
tour once in a fresh process whose numba cache is an empty folder.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .compiled import is_cached
from .machine import machine_description
from .model.current import CurrentProfile
from .model.packed import pack_vehicle
from .model.plant import initial_state
from .model.vehicle_file import load_vehicle
from .sim.integrator import PlantSettings
from .sim import openloop
from .sim.openloop import piecewise_thrust, run_thrust_schedule


def cache_is_warm() -> bool:
    """Whether numba's on-disk cache already holds the benchmarked kernels (checked before the first call)."""
    from .sim.closed_loop import run_ticks, run_ticks_of

    return all(is_cached(kernel) for kernel in (openloop._fly_schedule, openloop.bare_plant_steps, run_ticks,
                                                run_ticks_of(("ranging",))))


def _best_of(repeats: int, action) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        best = min(best, time.perf_counter() - start)
    return best


def run_benchmarks(repeats: int = 5, cold: bool = False) -> dict[str, float | str | bool]:
    """Measure the plant; returns the figures by name (times in seconds unless the name says otherwise).

    ``cold`` adds ``cold_compile_seconds`` and ``cold_compile_cpu_seconds`` (:func:`cold_compile_figures`,
    about a minute).
    """
    warm = cache_is_warm()
    vehicle = load_vehicle("mares")
    params = pack_vehicle(vehicle)
    settings = PlantSettings()
    current = CurrentProfile.constant((0.2, 0.3, 0.0))
    commands = piecewise_thrust([(0.0, (3.0, 3.0, 1.0, 1.0))], 600.0, settings.control_period)
    start = initial_state(position=(0.0, 0.0, 10.0))
    thrust = np.array([3.0, 3.0, 1.0, 1.0])

    began = time.perf_counter()
    openloop.bare_plant_steps(1, settings.step, start.copy(), thrust, params, current.times, current.velocities)
    run_thrust_schedule(params, commands[:1], start=start, current=current, settings=settings)
    compile_seconds = time.perf_counter() - began

    steps = 200_000
    loop_seconds = _best_of(repeats, lambda: openloop.bare_plant_steps(
        steps, settings.step, start.copy(), thrust, params, current.times, current.velocities))
    run_seconds = _best_of(repeats, lambda: run_thrust_schedule(params, commands, start=start, current=current,
                                                                settings=settings))
    plant_steps = int(round(600.0 / settings.step))
    from .mission.loading import load_mission
    from .missions import DEFAULT_MISSION
    from .flight.mission_run import fly

    tour = load_mission(DEFAULT_MISSION)
    flown = fly(tour)
    tour_seconds = _best_of(repeats, lambda: fly(tour))
    lbl_tour = lbl_variant(DEFAULT_MISSION)
    lbl_flown = fly(lbl_tour)
    lbl_seconds = _best_of(repeats, lambda: fly(lbl_tour))
    step_seconds = _best_of(repeats, lambda: step_loop(tour))
    interpreted = interpreted_real_time_factor()
    figures: dict[str, float | str | bool] = {
        "machine": machine_description(),
        "cache_warm": warm,
        "compile_or_load_seconds": compile_seconds,
        "rk4_step_microseconds": loop_seconds / steps * 1e6,
        "open_loop_600s_seconds": run_seconds,
        "open_loop_step_microseconds": run_seconds / plant_steps * 1e6,
        "open_loop_real_time_factor": 600.0 / run_seconds,
        "tour_simulated_seconds": float(flown.log.t[-1]),
        "tour_closed_loop_seconds": tour_seconds,
        "tour_real_time_factor": float(flown.log.t[-1]) / tour_seconds,
        "tour_positioning": tour.mission.positioning is not None,
        "lbl_tour_real_time_factor": float(lbl_flown.log.t[-1]) / lbl_seconds,
        "step_loop_real_time_factor": float(flown.log.t[-1]) / step_seconds,
        "interpreted_real_time_factor": interpreted,
        "run_command_seconds": run_command_seconds(),
    }
    figures.update(waves_figures(repeats))
    if cold:
        figures.update(cold_compile_figures())
    return figures


def waves_figures(repeats: int = 5) -> dict[str, float]:
    """The compiled loop (Simulation.run, the set-up apart) of the paper's depth experiment (missions/paper/
    vertical.toml, 100 Hz) in calm water and in the sea state of maresim.report.sea_state (64 components), as
    times real time on this machine: ``vertical_calm_real_time_factor``, ``vertical_waves_real_time_factor``."""
    import tomllib

    from .flight.simulation import Simulation
    from .mission.loading import load_mission
    from .missions import PAPER_MISSIONS
    from .report.sea_state import SEA_STATE

    data = tomllib.loads((PAPER_MISSIONS / "vertical.toml").read_text(encoding="utf-8"))
    figures = {}
    for name, waves in (("calm", None), ("waves", SEA_STATE)):
        loaded = load_mission({**data, **({"waves": dict(waves)} if waves else {})})
        Simulation(loaded).run()  # compiled (or loaded) once
        best = math.inf
        for _ in range(repeats):
            simulation = Simulation(loaded)
            began = time.perf_counter()
            simulation.run()
            best = min(best, time.perf_counter() - began)
        figures[f"vertical_{name}_real_time_factor"] = simulation.t / best
    return figures


#: The LBL positioning the tour flies with for ``lbl_tour_real_time_factor``: three beacons around its area, a
#: 2 s cycle, 5 % lost replies and 5 % reflected ones.
LBL_TOUR_POSITIONING = {
    "kind": "lbl", "ping_period": 2.0, "range_sigma": 0.3, "dropout": 0.05,
    "multipath": {"probability": 0.05, "extra_path": [2.0, 30.0]},
    "beacons": [{"name": "A", "position": [-20.0, -20.0, 30.0], "turnaround": 0.02},
                {"name": "B", "position": [160.0, -20.0, 30.0]}, {"name": "C", "position": [70.0, 90.0, 30.0]}],
}


def lbl_variant(path: Path):
    """The mission file ``path`` with its [positioning] replaced by LBL_TOUR_POSITIONING (its estimator the default
    one for ranges), loaded."""
    from .mission.loading import mission_from_dict
    from .validation import read_toml

    data = read_toml(path)
    data["positioning"] = LBL_TOUR_POSITIONING
    return mission_from_dict(data, source=f"{path} with LBL", base_dir=Path(path).parent)


def step_loop(loaded) -> None:
    """The tour flown from Python a control period at a time, as a user's own controller would drive it:
    read the state, set references (the tour's legs are not external: they cost the call, no more), step."""
    from .flight.simulation import Simulation

    simulation = Simulation(loaded)
    while not simulation.done:
        state = simulation.state
        simulation.set_references(u=0.6, r=-0.5 * state.psi)
        simulation.step()


#: Simulated seconds of the tour flown with compilation off (the same code, run by the interpreter).
INTERPRETED_SECONDS = 20.0


def interpreted_real_time_factor() -> float:
    """Real-time factor of the same closed loop run by the Python interpreter (numba's JIT disabled).

    It is the plain-numpy loop of the same model and controllers: the kernels' own source, each array
    operation done by numpy, timed in a subprocess over the first INTERPRETED_SECONDS of the tour.
    """
    script = (
        "import time\n"
        "from maresim.mission.loading import load_mission\n"
        "from maresim.missions import DEFAULT_MISSION\n"
        "from maresim.flight.mission_run import fly\n"
        f"loaded = load_mission(DEFAULT_MISSION, overrides={{'max_time': {INTERPRETED_SECONDS}}})\n"
        "start = time.perf_counter(); fly(loaded); print(time.perf_counter() - start)\n"
    )
    environment = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    output = subprocess.run([sys.executable, "-c", script], env=environment, capture_output=True, text=True,
                            check=True).stdout
    return INTERPRETED_SECONDS / float(output.strip().splitlines()[-1])


def run_command_seconds() -> float:
    """Wall time of ``maresim run`` of the default mission, plots included, in a fresh process."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "maresim.cli", "run", "--out", folder], capture_output=True, check=True)
        return time.perf_counter() - start


def cold_compile_seconds() -> float:
    """Wall time of importing maresim and flying the built-in tour once, with nothing compiled yet
    (:func:`cold_compile_figures`)."""
    return cold_compile_figures()["cold_compile_seconds"]


def cold_compile_figures(processes: int | None = None) -> dict[str, float]:
    """Wall time (``cold_compile_seconds``) and CPU time (``cold_compile_cpu_seconds``: user + system of the
    process and of its compile helper, which a loaded machine does not inflate as it does the wall time) of
    importing maresim and flying the built-in tour once, with nothing compiled yet, as the CLI's first run does
    it: the closed loop compiled by :func:`maresim.sim.parallel_compile.compile_closed_loop` (two processes on a
    machine with two cores; ``processes`` sets MARESIM_COMPILE_PROCESSES: 1 is the one-process compile of a
    library call of fly on a cold cache), then the flight.

    Timed inside a fresh process whose ``NUMBA_CACHE_DIR`` is a new empty folder (maresim's cache
    locator honours it, :mod:`maresim.compiled`), so every kernel of the closed loop is compiled; the
    folder is removed afterwards. A run that leaves that folder empty did not compile into it (the
    cache was found elsewhere) and is refused rather than reported.
    """
    script = (
        "import resource, time\n"
        "start = time.perf_counter()\n"
        "import maresim\n"
        "from maresim.mission.loading import load_mission\n"
        "from maresim.missions import DEFAULT_MISSION\n"
        "from maresim.flight.mission_run import fly\n"
        "from maresim.sim.parallel_compile import compile_closed_loop\n"
        "compile_closed_loop()\n"
        "fly(load_mission(DEFAULT_MISSION))\n"
        "usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]\n"
        "print(time.perf_counter() - start, sum(part.ru_utime + part.ru_stime for part in usage))\n"
    )
    with tempfile.TemporaryDirectory(prefix="maresim-cold-cache-") as folder:
        environment = {**os.environ, "NUMBA_CACHE_DIR": folder}
        if processes is not None:
            from .sim.parallel_compile import PROCESSES_VARIABLE

            environment[PROCESSES_VARIABLE] = str(processes)
        output = subprocess.run([sys.executable, "-c", script], env=environment, capture_output=True, text=True,
                                check=True).stdout
        if not any(Path(folder).rglob("*.nbi")):
            raise RuntimeError(f"the cold compile wrote no cache into NUMBA_CACHE_DIR={folder}: it was not cold")
    wall, *cpu = (float(value) for value in output.strip().splitlines()[-1].split())
    return {"cold_compile_seconds": wall, "cold_compile_cpu_seconds": cpu[0] if cpu else float("nan")}


def run_sweep_benchmark(runs: int, jobs: int | None = None) -> dict[str, float]:
    """Wall time and peak memory of a sweep of ``runs`` runs of the default mission on every core
    (:func:`_measured_sweep`)."""
    from .missions import DEFAULT_MISSION

    with tempfile.TemporaryDirectory() as folder:
        wall, main, worker = _measured_sweep(DEFAULT_MISSION, Path(folder), runs, jobs)
    return {"sweep_runs": runs, "sweep_seconds": wall, "sweep_peak_mib_main": main, "sweep_peak_mib_worker": worker}


#: A fresh, small process that runs the command of its arguments as its child and prints the child's output,
#: then its wall time (s) and peak RSS (MiB: os.wait4's, the largest process of the child's tree, as
#: /usr/bin/time's %M). Linux counts into a process's peak RSS the size of its parent's memory when it execs (it
#: keeps the larger), so a command started by the benchmark's own process, grown by the benchmarks it ran, read
#: that size (a 600 s run read 410 MiB for its own 355 MiB): started from this process, it reads its own.
_MEASURING_PARENT = """
import resource, subprocess, sys, time
start = time.perf_counter()
child = subprocess.Popen(sys.argv[1:], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
output, errors = child.communicate()
wall = time.perf_counter() - start
sys.stdout.write(output.decode())
if child.returncode != 0:
    sys.stderr.write(errors.decode()[-2000:])
    sys.exit(f"exit status {child.returncode}")
print(wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0)
"""


def measured_command(command: list[str]) -> tuple[str, float, float]:
    """``command``'s standard output, wall time (s) and peak RSS (MiB, the largest process of its tree), the
    command run as the child of a fresh, small process (_MEASURING_PARENT), not of this one. A command that fails
    raises RuntimeError naming it (a script given with -c by its first line), its exit status and the end of what
    it wrote on its standard error."""
    done = subprocess.run([sys.executable, "-c", _MEASURING_PARENT, *command], capture_output=True, text=True)
    if done.returncode != 0:
        shown = " ".join(part.strip().splitlines()[0] + (" ..." if "\n" in part.strip() else "") for part in command)
        raise RuntimeError(f"{shown} failed: {done.stderr.strip()[-2000:]}")
    *output, last = done.stdout.rstrip("\n").split("\n")
    wall, peak = (float(value) for value in last.split())
    return "\n".join(output), wall, peak


def _measured_sweep(mission: Path, out: Path, runs: int, jobs: int | None = None) -> tuple[float, float, float]:
    """A sweep of ``runs`` runs of ``mission`` on ``jobs`` processes (every core by default) into ``out``, in a
    process of its own (measured_command: its children are the sweep's workers alone): its wall time and the peak
    RSS (MiB) of its main process and of its largest worker."""
    script = (
        "import resource, sys, time\n"
        "from pathlib import Path\n"
        "from maresim.campaign.sweep import SweepPlan, run_sweep\n"
        "start = time.perf_counter()\n"
        f"run_sweep(SweepPlan(mission_path=Path({str(mission)!r}), runs={runs}, seed=1), Path({str(out)!r}), "
        f"jobs={jobs!r})\n"
        "print(time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,\n"
        "      resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0)\n"
    )
    output, _, _ = measured_command([sys.executable, "-c", script])
    wall, main, worker = (float(value) for value in output.strip().splitlines()[-1].split())
    return wall, main, worker


#: The endurance benchmarks' mission (issue 12): a line, a circle, then a hold to max_time, on the true state.
ENDURANCE_MISSION = """
name = "endurance"
vehicle = "mares"
seed = 1
max_time = {max_time}

[start]
position = [0.0, 0.0, 0.0]
attitude_deg = [0.0, 0.0, 0.0]

[current]
velocity = [0.1, 0.15, 0.0]

[[legs]]
name = "line"
vertical = {{ mode = "depth", depth = 5.0 }}
horizontal = {{ mode = "line", start = [0.0, 30.0], end = [100.0, 30.0], u = 0.6 }}
until = {{ arrived = true }}

[[legs]]
name = "circle"
vertical = {{ mode = "depth", depth = 10.0 }}
horizontal = {{ mode = "circle", center = [120.0, 40.0], radius = 8.0, direction = "ccw", u = 0.6, law = "feedforward" }}
until = {{ laps = 2 }}

[[legs]]
name = "hold"
vertical = {{ mode = "depth", depth = 10.0 }}
horizontal = {{ mode = "goto", target = [100.0, 0.0], u = 0.6 }}
"""
#: The endurance missions' lengths (s): the marginal speed is taken between the 600 s and 6,000 s runs.
ENDURANCE_SECONDS = (600.0, 3600.0, 6000.0, 36000.0)
#: The section the endurance mission flies with for the marginal speed with positioning: the paper's fixes.
ENDURANCE_POSITIONING = "\n[positioning]\nrate_hz = 0.5\nsigma = 1.5\n"


def endurance_mission(folder: Path, max_time: float, positioning: bool = False) -> Path:
    """The endurance mission of ``max_time`` seconds (on the paper's acoustic fixes with ``positioning``),
    written into ``folder``."""
    path = Path(folder) / f"endurance-{max_time:.0f}{'-positioning' if positioning else ''}.toml"
    path.write_text(ENDURANCE_MISSION.format(max_time=max_time) + (ENDURANCE_POSITIONING if positioning else ""))
    return path


#: How many pairs of runs (600 s then 6,000 s, one after the other) the marginal speed is taken over. The figure
#: is the difference of two walls of about 3.5 and 4.5 s that each vary by a second from run to run on a quiet
#: 2-core machine (the figure worker's start, the host): the difference of the best of each length read 3,366 to
#: 47,682 x over four sets of 6 pairs of one code, the median of the pairs' differences 5,668 to 8,457 x.
MARGINAL_PAIRS = 6


def marginal_speed(folder: Path, positioning: bool, pairs: int = MARGINAL_PAIRS) -> float:
    """The marginal end-to-end speed of `maresim run` (on the true state, or on the paper's acoustic fixes with
    ``positioning``): (6,000 - 600) / the median over ``pairs`` pairs of (the wall of the endurance mission of
    6,000 s - that of 600 s run just before it), so that the two runs of a pair see the same load; NaN when that
    median is not positive (the noise larger than the flight: not measured)."""
    differences = []
    for _ in range(pairs):
        short, long = (_timed_command(["run", str(endurance_mission(folder, seconds, positioning=positioning)),
                                       "--out", str(Path(folder) / "run-marginal")])[0] for seconds in (600.0, 6000.0))
        differences.append(long - short)
    median = statistics.median(differences)
    return (6000.0 - 600.0) / median if median > 0.0 else float("nan")


def _timed_command(arguments: list[str]) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MiB; the largest process of the command's tree, as /usr/bin/time's %M) of
    running ``python -m maresim.cli`` with ``arguments`` (measured_command)."""
    _, wall, peak = measured_command([sys.executable, "-m", "maresim.cli", *arguments])
    return wall, peak


def run_endurance_benchmarks(repeats: int = 2, sweep_runs: int = 20) -> dict[str, float]:
    """``maresim run`` of the endurance mission at each of ENDURANCE_SECONDS (best wall of ``repeats``, its
    peak RSS), the marginal end-to-end speed between 600 s and 6,000 s (on the true state, and on acoustic
    fixes: :func:`marginal_speed`), and a sweep of ``sweep_runs`` runs of
    the 36,000 s mission on every core (wall, peak RSS of the largest worker; 0 runs: none)."""
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder:
        for seconds in ENDURANCE_SECONDS:
            mission = endurance_mission(Path(folder), seconds)
            runs = [_timed_command(["run", str(mission), "--out", str(Path(folder) / "run")]) for _ in range(repeats)]
            figures[f"endurance_{seconds:.0f}_seconds"] = min(wall for wall, _ in runs)
            figures[f"endurance_{seconds:.0f}_peak_mib"] = max(peak for _, peak in runs)
            size = sum(part.stat().st_size for part in (Path(folder) / "run" / "log.parquet").iterdir())
            figures[f"endurance_{seconds:.0f}_log_mb"] = size / 1e6
        figures["endurance_marginal_real_time_factor"] = marginal_speed(Path(folder), positioning=False)
        figures["endurance_positioning_marginal_real_time_factor"] = marginal_speed(Path(folder), positioning=True)
        if sweep_runs:
            figures.update(_endurance_sweep(endurance_mission(Path(folder), 36000.0), Path(folder) / "sweep",
                                            sweep_runs))
    return figures


def _endurance_sweep(mission: Path, out: Path, runs: int) -> dict[str, float]:
    """A sweep of ``runs`` runs of ``mission`` on every core (_measured_sweep): wall time and the peak RSS of
    the main process and of the largest worker."""
    wall, main, worker = _measured_sweep(mission, out, runs)
    return {"endurance_sweep_runs": runs, "endurance_sweep_seconds": wall, "endurance_sweep_peak_mib_main": main,
            "endurance_sweep_peak_mib_worker": worker}


README_START, README_END = "<!-- benchmarks:start -->", "<!-- benchmarks:end -->"


def markdown_table(figures: dict, sweep: dict | None, command: str, date: str) -> str:
    """The benchmark figures as the README's table (machine, command and date above it)."""
    rows = [
        ("RK4 plant step, bare compiled loop", f"{figures['rk4_step_microseconds']:.2f} us", "<= 2 us"),
        ("600 s open-loop run (60,000 plant steps)", f"{figures['open_loop_600s_seconds'] * 1e3:.1f} ms", "<= 50 ms"),
        (f"closed loop, default mission ({figures['tour_simulated_seconds']:.0f} s, acoustic positioning on)",
         f"{figures['tour_real_time_factor']:,.0f} x real time", ">= 5,000 x"),
        ("the same tour on LBL ranges (3 beacons, 2 s cycles, 5 % of replies lost, 5 % reflected)",
         f"{figures['lbl_tour_real_time_factor']:,.0f} x real time", ">= 5,000 x"),
        ("the same run stepped from Python (`Simulation`: state, set_references, step each tick)",
         f"{figures['step_loop_real_time_factor']:,.0f} x real time", ">= 2,000 x"),
        ("the same loop interpreted (numba off)", f"{figures['interpreted_real_time_factor']:,.0f} x real time",
         "(reference)"),
        ("`maresim run` of the default mission, plots included", f"{figures['run_command_seconds']:.2f} s", "<= 2 s"),
    ]
    if "vertical_waves_real_time_factor" in figures:
        rows += [
            ("compiled loop, the paper's depth experiment (100 Hz), calm water",
             f"{figures['vertical_calm_real_time_factor']:,.0f} x real time", "(reference)"),
            ("the same in waves (JONSWAP, 64 components: docs/missions.md, [waves])",
             f"{figures['vertical_waves_real_time_factor']:,.0f} x real time", ">= 3,000 x"),
        ]
    if "endurance_36000_seconds" in figures:
        rows += [
            ("`maresim run` of a 36,000 s (10 h) mission, true state, plots included",
             f"{figures['endurance_36000_seconds']:.1f} s, peak RSS {figures['endurance_36000_peak_mib']:.0f} MiB",
             "<= 12 s, <= 400 MB"),
            ("peak RSS of that run minus that of the same mission of 3,600 s",
             f"{figures['endurance_36000_peak_mib'] - figures['endurance_3600_peak_mib']:+.0f} MiB", "<= 100 MB"),
            (f"marginal end-to-end speed (`maresim run` of 6,000 s minus 600 s, median of {MARGINAL_PAIRS} pairs)",
             f"{figures['endurance_marginal_real_time_factor']:,.0f} x real time", ">= 5,000 x"),
            ("the same on acoustic positioning (the paper's 0.5 Hz, 1.5 m fixes)",
             f"{figures['endurance_positioning_marginal_real_time_factor']:,.0f} x real time", ">= 5,000 x"),
            ("`log.parquet` per hour of mission at 100 Hz (true state)",
             f"{figures['endurance_36000_log_mb'] / 10.0:.0f} MB", "(measured)"),
            (f"sweep of {figures['endurance_sweep_runs']:.0f} runs of the 10 h mission on every core "
             "(peak RSS of the largest worker)",
             f"{figures['endurance_sweep_seconds']:.0f} s, {figures['endurance_sweep_peak_mib_worker']:.0f} MiB",
             "<= 500 MB a worker"),
        ]
    if "cold_compile_seconds" in figures:
        rows.append(("cold compile (first run, empty cache)", f"{figures['cold_compile_seconds']:.1f} s",
                     "<= 20 % above before"))
    if sweep:
        rows.append((f"sweep of {sweep['sweep_runs']:,} runs of the default mission",
                     f"{sweep['sweep_seconds']:.0f} s", "<= 120 s for 1,000"))
        rows.append(("peak memory of that sweep (main process / largest worker)",
                     f"{sweep['sweep_peak_mib_main']:.0f} / {sweep['sweep_peak_mib_worker']:.0f} MiB", "<= 1 GiB"))
    lines = [README_START, "", f"Measured on {date} with `{command}` on: {figures['machine']}.", "",
             "| what | measured | target |", "|---|---|---|"]
    lines += [f"| {what} | {value} | {target} |" for what, value, target in rows]
    return "\n".join(lines + ["", README_END])


def write_readme_table(readme: Path, table: str) -> None:
    """Replace the text between the benchmark markers of ``readme`` with ``table``."""
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme} has no {README_START} ... {README_END} block to replace")
    before, rest = text.split(README_START, 1)
    after = rest.split(README_END, 1)[1]
    readme.write_text(before + table + after)


#: The coefficients of the identification benchmark (issue 21: 8 coefficients from 10 minutes at 50 Hz).
IDENTIFY_FREE = ("X_u", "X_uu", "X_udot", "N_r", "N_rr", "Z_w", "Z_ww", "M_q")
#: The factor on each of those coefficients in the plant the benchmark's trials fly against (20-40 % off).
IDENTIFY_FACTORS = (1.3, 0.7, 1.2, 1.4, 0.7, 1.3, 0.8, 1.4)


def identify_benchmark(time_scale: float = 1.1) -> dict[str, float]:
    """Time maresim identify of IDENTIFY_FREE from the designed trials (maresim trials design, each step held
    ``time_scale`` times its time: about 600 s in all) flown closed loop at 50 Hz against a plant whose
    IDENTIFY_FREE are IDENTIFY_FACTORS times the nominal MARES's; the trials are the runs' logs (every state
    channel at 50 Hz, the thrust commands after the allocation). Returns the wall and CPU seconds of identify alone, the trials' seconds and samples, the
    replays flown and the largest |estimate / truth - 1|."""
    import pandas as pd

    from .api import fly
    from .control.allocation import allocate_pair
    from .model.state import POSE_AND_VELOCITY
    from .trials import Trial, TrialSource, design_trials, identify
    from .trials.parameters import PARAMETERS, with_values

    vehicle = load_vehicle("mares")
    truth = np.array([PARAMETERS[name].value_in(vehicle) for name in IDENTIFY_FREE]) * np.array(IDENTIFY_FACTORS)
    plant = with_values(vehicle, dict(zip(IDENTIFY_FREE, truth)), source="benchmark plant")
    trials = []
    commands = [f"f_{name}_cmd" for name in ("port", "starboard", "fore", "aft")]
    for design in design_trials("mares", time_scale=time_scale):
        log = fly(design.mission, plant=plant, gains={"loop": {"control_period": 0.02}}).log
        frame = log[["t", *POSE_AND_VELOCITY, *commands]].copy()
        thrust = frame[commands].to_numpy()
        for first in (0, 2):  # the commands as the allocation sent them to the thrusters
            limit = vehicle.thrusters_in_order()[first].max_force
            pairs = [allocate_pair(a, b, limit) for a, b in thrust[:, first:first + 2]]
            frame[commands[first:first + 2]] = np.array(pairs)
        frame.attrs["units"] = {}
        trials.append(Trial(design.name, frame.iloc[:-1].reset_index(drop=True),
                            TrialSource(path=f"bench:{design.name}", format="maresim run", columns={})))
    wall, cpu = time.perf_counter(), time.process_time()
    found = identify(trials, vehicle, list(IDENTIFY_FREE))
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    error = np.abs(found.parameters["estimate"].to_numpy() / truth - 1.0)
    return {"identify_seconds": wall, "identify_cpu_seconds": cpu,
            "identify_trial_seconds": float(sum(trial.data["t"].iloc[-1] - trial.data["t"].iloc[0]
                                                for trial in trials)),
            "identify_samples": float(sum(int(trial.data[list(POSE_AND_VELOCITY)].notna().sum().sum())
                                          for trial in trials)),
            "identify_replays": float(found.evaluations), "identify_largest_error": float(error.max()),
            "identify_flagged": float(int(found.parameters["flagged"].sum()))}
