"""Monte Carlo sweeps: N seeded runs of a mission, dispersed, on local processes or a Dask cluster.

Run k of a sweep with seed S takes the k-th child of ``numpy.random.SeedSequence(S).spawn(N)``,
built directly as ``SeedSequence(S, spawn_key=(k,))`` (the same child, in O(1)); that child gives
both the run's mission seed (every sensor stream of the run) and the generator that draws its
dispersed values. So run k is the same alone (``maresim run --sweep-run k``) as inside the sweep, on
any number of workers, in any order.

The output folder is locked for the whole sweep (:mod:`maresim.output_folder`). The plan (seed,
runs, the SHA-256 of the mission and dispersion files) is recorded in ``sweep.plan.json`` before the
first run, and ``resume`` refuses a plan that differs. Results stream to disk: every finished batch
of rows is written atomically as its own Parquet part, so a part is whole or absent. An interrupted
sweep keeps every part; ``resume`` computes only the missing runs. At the end the parts are merged
into ``runs.parquet``, one row per run sorted by index, and then removed; rows of a part that
``runs.parquet`` already holds are dropped, so a merge interrupted at any point can be repeated.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
import socket
import sys
import threading
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from ..errors import InputError, MaresimError, describe_value
from ..flight.run_folder import LOG_NAME, SUMMARY_NAME
from ..mission.loading import LoadedMission, load_mission
from ..output_folder import OutputFolder, folder_kind, using, write_atomic
from ..processes import worker_start
from .sweep_folder import (  # noqa: F401  (SUMMARY_FILE: the CLI reads it from here)
    BASE_COLUMNS, DISPERSION_COPY, FOLDER_KIND, JUDGED_COLUMNS, PARTS_FOLDER, PATHS_FOLDER, PLAN_FILE, RUNS_FILE,
    SUMMARY_FILE,
)

#: How many runs a worker task flies before it hands its rows back.
BATCH_SIZE = 8
#: Batches handed to the executor ahead of the results, per worker (bounds the memory of huge sweeps).
BATCHES_AHEAD = 2
#: Path samples kept per run for the overlay plot, and how many runs keep theirs.
PATH_POINTS, PATH_RUNS = 200, 40
#: Limits, with their reasons in docs/campaigns.md.
MAX_RUNS = 1_000_000
JOBS_PER_CORE = 4
HANDSHAKE_TIMEOUT = 10.0
LOCAL_SCHEDULER = "local"
_SCHEDULER_FORM = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)"
                             r":(?P<port>[0-9]{1,5})")


class SweepStopped(MaresimError):
    """The sweep was stopped from outside (a signal); the parts written so far are kept for ``resume``."""


@dataclasses.dataclass(frozen=True, slots=True)
class SweepPlan:
    """What to fly: a mission file, an optional dispersion file, how many runs and the sweep's seed."""

    mission_path: Path
    runs: int
    seed: int
    dispersion_path: Path | None = None

    def __post_init__(self) -> None:
        problems = []
        if not 1 <= self.runs <= MAX_RUNS:
            problems.append(f"runs = {self.runs!r}: must be in [1, {MAX_RUNS}]")
        if self.seed < 0:
            problems.append(f"seed = {self.seed!r}: must be >= 0")
        if problems:
            raise InputError(problems, source="sweep")


def run_seed_sequence(plan: SweepPlan, index: int) -> np.random.SeedSequence:
    """Child ``index`` of ``SeedSequence(plan.seed).spawn(plan.runs)``, without spawning the others."""
    if not 0 <= index < plan.runs:
        raise InputError([f"sweep run = {index!r}: must be in [0, {plan.runs - 1}] (the sweep has {plan.runs} runs)"])
    return np.random.SeedSequence(plan.seed, spawn_key=(index,))


def sweep_run(plan: SweepPlan, index: int, base: LoadedMission | None = None, dispersion=None):
    """Run ``index`` of the sweep as a mission: (its seed, its dispersed values, the loaded mission)."""
    child = run_seed_sequence(plan, index)
    mission_seed = int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    base = base if base is not None else load_mission(plan.mission_path)
    seeded = dataclasses.replace(base, mission=dataclasses.replace(base.mission, seed=mission_seed))
    if dispersion is None and plan.dispersion_path is not None:
        from .dispersion import load_dispersion

        dispersion = load_dispersion(plan.dispersion_path)
    if dispersion is None:
        return mission_seed, {}, seeded
    from .dispersion import apply, draw

    # on a grid of P points and plan.runs = P x repeats, run k flies point k // repeats (= k P // plan.runs)
    point = index * dispersion.grid_size // plan.runs
    values = draw(dispersion, np.random.default_rng(child.spawn(1)[0]), point)
    return mission_seed, values, apply(seeded, values)


def sweep_plan(mission_path: Path, runs: int, seed: int, dispersion_path: Path | None = None) -> SweepPlan:
    """The plan of ``maresim sweep``: ``runs`` runs, or ``runs`` per grid point when the dispersion file has grid
    parameters (the Cartesian product of their points), within the limit of MAX_RUNS runs in all."""
    points = 1
    if dispersion_path is not None:
        from .dispersion import load_dispersion

        dispersion = load_dispersion(dispersion_path)
        points = dispersion.grid_size
        if points > 1 and runs * points > MAX_RUNS:
            sizes = " x ".join(f"{len(values)} ({path})" for path, values in dispersion.grid)
            raise InputError([f"runs = {runs!r}: the grid has {sizes} = {points} points, so {runs} run(s) per point "
                              f"make {runs * points} runs, above the sweep's limit of {MAX_RUNS}"],
                             source=str(dispersion_path))
    return SweepPlan(mission_path=mission_path, runs=runs * points, seed=seed, dispersion_path=dispersion_path)


def _flatten(summary: dict) -> dict:
    row: dict = {}
    for leg in summary["legs"]:
        for name, value in leg.items():
            if name in ("index", "name", "vertical_mode", "horizontal_mode"):
                continue
            if isinstance(value, bool):
                value = float(value)
            if value is None or isinstance(value, (int, float)):
                row[f"leg{leg['index']}.{name}"] = np.nan if value is None else float(value)
    return row


def _thinned_path(log) -> np.ndarray:
    step = max(1, len(log) // PATH_POINTS)
    return np.column_stack([log["x"][::step], log["y"][::step]]).astype(np.float32)


def fly_run(plan: SweepPlan, index: int, base: LoadedMission, dispersion) -> tuple[dict, np.ndarray | None]:
    """Fly run ``index`` streamed (memory that does not grow with the mission: no log is kept, the summary
    is accumulated as it flies); a run that fails is a row with its status and reason, never an exception."""
    from ..flight.mission_run import fly_streamed, summary_of
    from .dispersion import column_name

    row: dict = {"index": index}
    try:
        mission_seed, values, loaded = sweep_run(plan, index, base, dispersion)
        row["seed"] = mission_seed
        row.update({f"dispersed.{column_name(name)}": float(value) for name, value in values.items()})
        result = fly_streamed(loaded, figures=index < PATH_RUNS)  # the figure log gives the overlay's path
        summary = summary_of(result)
        row["status"] = result.status
        row["reason"] = result.message or ""
        row.update(_flatten(summary))
        return row, (_thinned_path(result.log) if index < PATH_RUNS else None)
    except MaresimError as exc:
        row.setdefault("seed", -1)
        row["status"], row["reason"] = "failed", f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a run must never end the sweep; its reason is kept
        row.setdefault("seed", -1)
        row["status"] = "failed"
        where = traceback.extract_tb(exc.__traceback__)[-1]
        row["reason"] = f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:{where.lineno})"
    return row, None


def fly_batch(plan: SweepPlan, indices: list[int]) -> list[tuple[dict, np.ndarray | None]]:
    """A worker's task: load the mission and dispersion once, fly a batch of runs."""
    base = load_mission(plan.mission_path)
    dispersion = None
    if plan.dispersion_path is not None:
        from .dispersion import load_dispersion

        dispersion = load_dispersion(plan.dispersion_path)
    return [fly_run(plan, index, base, dispersion) for index in indices]


def _batches(indices: Iterable[int], size: int) -> Iterator[list[int]]:
    """The indices in lists of ``size``, drawn lazily (a sweep of a million runs builds no list of them)."""
    indices = iter(indices)
    while batch := list(itertools.islice(indices, size)):
        yield batch


# --- the plan record -------------------------------------------------------------------------------


def _file_record(path: Path) -> dict:
    return {"path": str(Path(path).resolve()), "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest()}


def plan_record(plan: SweepPlan) -> dict:
    """What ``sweep.plan.json`` holds: seed, runs, and the path and SHA-256 of each input file."""
    return {"seed": plan.seed, "runs": plan.runs, "mission": _file_record(plan.mission_path),
            "dispersion": _file_record(plan.dispersion_path) if plan.dispersion_path is not None else None}


def _file_difference(name: str, option: str, recorded: dict | None, now: dict | None) -> str | None:
    if recorded is None and now is None:
        return None
    if recorded is None:
        return f"{name}: this sweep was started without one, {option} is {now['path']}"
    if now is None:
        return f"{name}: this sweep was started with {recorded['path']}, {option} is not given"
    if recorded["sha256"] == now["sha256"]:
        return None  # the same bytes, wherever they are now
    if recorded["path"] == now["path"]:
        return (f"{name}: {now['path']} has changed since this sweep was started "
                f"(SHA-256 {recorded['sha256'][:12]}... then, {now['sha256'][:12]}... now)")
    return (f"{name}: this sweep was started with {recorded['path']} (SHA-256 {recorded['sha256'][:12]}...), "
            f"{option} is {now['path']} (SHA-256 {now['sha256'][:12]}...)")


def plan_differences(recorded: dict, now: dict) -> list[str]:
    """What differs between the recorded plan and this one, one line each (empty: the same plan)."""
    problems = [f"{key}: this sweep was started with {recorded[key]}, {option} is {now[key]}"
                for key, option in (("seed", "--seed"), ("runs", "--runs")) if recorded[key] != now[key]]
    for key, option in (("mission", "the mission file"), ("dispersion", "--disperse")):
        problem = _file_difference(key, option, recorded[key], now[key])
        if problem:
            problems.append(problem)
    return problems


def _recorded_plan(path: Path) -> dict:
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
        for key in ("seed", "runs", "mission", "dispersion"):
            recorded[key]  # noqa: B018 (a missing key is a damaged record)
        return recorded
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise InputError([f"is not a readable plan record ({type(exc).__name__}: {exc}); "
                          f"the sweep cannot be resumed safely: choose another --out"], source=str(path)) from None


def _check_folder(folder: OutputFolder, plan: SweepPlan, resume: bool, base: LoadedMission) -> None:
    """Refuse a folder holding a sweep (without ``resume``) or a different plan (with it); record the plan,
    the base mission as flown with its input files (maresim.flight.provenance) and the dispersion file.
    A run's folder is refused, by its recorded kind or (written before kinds were recorded) its files."""
    path = folder.path
    ran = [name for name in (SUMMARY_NAME, LOG_NAME) if (path / name).exists()]
    if ran and folder_kind(path) is None:
        raise InputError([f"holds a run ({' and '.join(ran)}): a sweep is never written into a run's folder; "
                          f"choose another --out"], source=f"output folder {path}")
    folder.claim(FOLDER_KIND)
    held = [name for name in (RUNS_FILE, PARTS_FOLDER) if (path / name).exists()]
    record = plan_record(plan)
    if (path / PLAN_FILE).exists() or held:
        if not resume:
            raise InputError([f"{path} already holds a sweep; use --resume to complete it or choose another --out"])
        if not (path / PLAN_FILE).exists():
            raise InputError([f"{path} holds {' and '.join(held)} but no {PLAN_FILE} (a sweep of an older maresim?): "
                              f"its plan cannot be checked, so it is not resumed; choose another --out"])
        problems = plan_differences(_recorded_plan(path / PLAN_FILE), record)
        if problems:
            raise InputError(problems, source=f"{path}: --resume of another plan")
        return
    from ..flight.provenance import flown_files, provenance

    for name, content in flown_files(base).items():
        folder.write_bytes(name, content)
    if plan.dispersion_path is not None:
        folder.write_bytes(DISPERSION_COPY, Path(plan.dispersion_path).read_bytes())
    origin = provenance(base)
    record["provenance"] = {key: origin[key] for key in ("maresim", "python", "numpy", "numba", "inputs")}
    folder.write_text(PLAN_FILE, json.dumps(record, indent=2) + "\n")


# --- parts and the merge ---------------------------------------------------------------------------


def _write_part(parts: Path, batch: list[tuple[dict, np.ndarray | None]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    for row, path in batch:  # paths first: a part on disk implies its paths are whole
        if path is not None:
            write_atomic(parts / f"path-{row['index']:07d}.npy", lambda file, path=path: np.save(file, path))
    first = min(row["index"] for row, _ in batch)
    rows = [row for row, _ in batch]
    columns = sorted({key for row in rows for key in row})
    table = pa.table({name: [row.get(name) for row in rows] for name in columns})
    write_atomic(parts / f"part-{first:07d}.parquet", lambda file: pq.write_table(table, file))


def _part_files(out_dir: Path) -> list[Path]:
    parts = out_dir / PARTS_FOLDER
    return sorted(parts.glob("part-*.parquet")) if parts.is_dir() else []


def _read_table(path: Path, columns: list[str] | None = None):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as exc:
        raise MaresimError(f"{path}: not a readable Parquet file ({exc}); remove it to fly its runs again "
                           f"with --resume") from None


def completed_indices(out_dir: Path) -> set[int]:
    """Indices already in runs.parquet or in its parts (what ``resume`` skips)."""
    done: set[int] = set()
    tables = [out_dir / RUNS_FILE] if (out_dir / RUNS_FILE).exists() else []
    for path in tables + _part_files(out_dir):
        done.update(_read_table(path, columns=["index"]).column("index").to_pylist())
    return done


def _ordered(table, dispersed: tuple[str, ...] = ()):
    """The columns in their documented order: BASE_COLUMNS, JUDGED_COLUMNS, the dispersed values in the order
    of ``dispersed`` (the dispersion file's paths; any other dispersed column after them, sorted), the rest
    sorted."""
    from .dispersion import column_name

    names = table.column_names
    ordered = [name for name in BASE_COLUMNS + JUDGED_COLUMNS if name in names]
    ordered += [name for name in (f"dispersed.{column_name(path)}" for path in dispersed) if name in names]
    ordered += sorted(name for name in names if name.startswith("dispersed.") and name not in ordered)
    ordered += sorted(name for name in names if name not in ordered)
    return table.select(ordered)


def merge_parts(folder: OutputFolder, loaded: LoadedMission, dispersed: tuple[str, ...] = ()):
    """Merge runs.parquet and the parts into runs.parquet (sorted by index, judged against the mission's
    requirements, the dispersed columns in the order of ``dispersed``: the dispersion file's paths); returns
    the table. Repeating it after an interruption at any point is harmless."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from .summary import flown_statuses, judge

    out_dir = folder.path
    tables = [_read_table(out_dir / RUNS_FILE)] if (out_dir / RUNS_FILE).exists() else []
    merged = set(tables[0].column("index").to_pylist()) if tables else set()
    parts = _part_files(out_dir)
    for part in parts:  # rows a previous merge already wrote (it was stopped before removing the parts)
        table = _read_table(part)
        tables.append(table.filter(pc.invert(pc.is_in(table.column("index"), value_set=pa.array(sorted(merged),
                                                                                              type=pa.int64())))))
    table = pa.concat_tables(tables, promote_options="default").sort_by("index")
    indices = table.column("index").to_pylist()
    if len(indices) != len(set(indices)):
        raise MaresimError(f"{out_dir}: two parts of {PARTS_FOLDER} hold the same runs; remove one of them")
    table = table.drop_columns([name for name in JUDGED_COLUMNS if name in table.column_names])
    passed, failed = judge(table, dict(loaded.mission.requirements), flown_statuses(loaded))
    table = _ordered(table.append_column("passed", pa.array(passed, type=pa.bool_()))
                     .append_column("failed_requirements", pa.array(failed, type=pa.string())), dispersed)
    folder.write(RUNS_FILE, lambda file: pq.write_table(table, file))
    if parts or (out_dir / PARTS_FOLDER).is_dir():
        paths = folder.subfolder(PATHS_FOLDER)
        for path in (out_dir / PARTS_FOLDER).glob("path-*.npy"):
            os.replace(path, paths / path.name)
        for part in parts:
            part.unlink()
        if not any((out_dir / PARTS_FOLDER).iterdir()):
            (out_dir / PARTS_FOLDER).rmdir()
    return table


# --- executors -------------------------------------------------------------------------------------


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's processes now; ProcessPoolExecutor has no public way to before Python 3.14."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()


def _local(plan: SweepPlan, batches: Iterator[list[int]], workers: int) -> Iterator[list]:
    if workers == 1:
        for batch in batches:
            yield fly_batch(plan, batch)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_start, initargs=(os.getpid(),))
    pending: set = set()
    try:
        pending = {pool.submit(fly_batch, plan, batch) for batch in itertools.islice(batches, BATCHES_AHEAD * workers)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                rows = future.result()
                pending.update(pool.submit(fly_batch, plan, batch) for batch in itertools.islice(batches, 1))
                yield rows
    except BrokenProcessPool:
        raise MaresimError("a worker process of the sweep died (killed from outside, or out of memory); "
                           "the runs written so far are kept: --resume flies the rest") from None
    finally:
        if pending:  # stopped early (a signal, an error, the consumer gone): no worker may outlive the sweep
            _stop_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def check_scheduler(address: str) -> tuple[str, int] | None:
    """(host, port) of a ``tcp://HOST:PORT`` address, None for 'local'; any other form is an InputError."""
    if address == LOCAL_SCHEDULER:
        return None
    match = _SCHEDULER_FORM.fullmatch(address)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise InputError([f"scheduler = {describe_value(address)}: must be 'local' or tcp://HOST:PORT with PORT in "
                          f"[1, 65535], for example tcp://10.0.0.5:8786"])
    return match["host"].strip("[]"), int(match["port"])


async def _identity(address: str, timeout: float):
    from distributed.comm import connect

    comm = await connect(address, timeout=2 * timeout)  # the deadline is the caller's wait_for
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe_scheduler(address: str, timeout: float = HANDSHAKE_TIMEOUT) -> None:
    """Refuse (InputError) a scheduler that cannot be reached, or does not answer as a Dask scheduler
    within ``timeout`` seconds in all. The deadline is ours: Dask alone waits forever on a silent peer."""
    host, port = check_scheduler(address)
    where = f"scheduler = {address!r}"
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise InputError([f"{where}: cannot be reached ({exc.strerror or type(exc).__name__})"]) from None
    answer: dict = {}

    def ask() -> None:
        try:
            answer["identity"] = asyncio.run(asyncio.wait_for(_identity(address, timeout), timeout))
        except BaseException as exc:  # garbage can fail anywhere in Dask's reader (a 3 EiB frame...)
            answer["error"] = exc

    asker = threading.Thread(target=ask, name="maresim-scheduler-probe", daemon=True)
    asker.start()
    asker.join(timeout + 1.0)  # the margin lets wait_for report first
    error = answer.get("error")
    if asker.is_alive() or isinstance(error, (TimeoutError, asyncio.TimeoutError)):
        raise InputError([f"{where}: no answer as a Dask scheduler within {timeout:g} s"])
    identity = answer.get("identity")
    if error is not None or not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        what = type(error).__name__ if error is not None else f"it answered {describe_value(identity)}"
        raise InputError([f"{where}: something answers there, but not a Dask scheduler ({what})"])


def _dask(plan: SweepPlan, batches: Iterator[list[int]], scheduler: str, workers: int,
          timeout: float) -> Iterator[list]:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if scheduler == LOCAL_SCHEDULER:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout=f"{timeout}s")
            workers = max(1, sum(client.nthreads().values()))
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise MaresimError(f"scheduler = {scheduler!r}: lost before the sweep began ({exc})") from None
    outstanding: set = set()  # a future dropped once read lets the cluster free its result
    try:
        futures = as_completed(loop=client.loop)

        def submit(batch: list[int]) -> None:
            future = client.submit(fly_batch, plan, batch, pure=False)
            outstanding.add(future)
            futures.add(future)

        for batch in itertools.islice(batches, BATCHES_AHEAD * workers):
            submit(batch)
        for future in futures:
            rows = future.result()
            outstanding.discard(future)
            for batch in itertools.islice(batches, 1):
                submit(batch)
            yield rows
    finally:
        if outstanding:
            client.cancel(list(outstanding))
        client.close()
        if cluster is not None:
            cluster.close()


# --- the sweep -------------------------------------------------------------------------------------


def available_cores() -> int:
    return os.cpu_count() or 1


def max_jobs() -> int:
    """The most local worker processes a sweep may ask for: JOBS_PER_CORE per core of this machine."""
    return JOBS_PER_CORE * available_cores()


@dataclasses.dataclass(frozen=True, slots=True)
class SweepOutcome:
    out_dir: Path
    runs: int
    computed: int
    failed: int
    table_path: Path


def run_sweep(plan: SweepPlan, out_dir: Path | OutputFolder, *, jobs: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress: Callable[[int, int], None] | None = None,
              handshake_timeout: float = HANDSHAKE_TIMEOUT, plots: bool = True) -> SweepOutcome:
    """Fly every run of ``plan`` not yet done and write runs.parquet, sweep.json and the plots (none without
    ``plots``: ``maresim sweep --no-plots``, every other file the same).

    ``progress(done, total)`` is called before the first run and after each part is on disk (a hook:
    an exception it raises stops the sweep there, keeping the parts). Whatever ends the sweep early
    (an exception, a signal handler raising :class:`SweepStopped`), no worker process outlives it.
    """
    from .summary import write_sweep_summary

    problems = []
    if jobs is not None and not 1 <= jobs <= max_jobs():
        problems.append(f"jobs = {jobs!r}: must be in [1, {max_jobs()}] ({JOBS_PER_CORE} per core; "
                        f"this machine has {available_cores()})")
    if jobs is not None and scheduler is not None and scheduler != LOCAL_SCHEDULER:
        problems.append(f"jobs = {jobs!r}: a Dask cluster (scheduler = {scheduler!r}) runs its own workers; "
                        f"jobs applies to local processes and to --scheduler local")
    if problems:
        raise InputError(problems, source="sweep")
    remote = scheduler is not None and check_scheduler(scheduler) is not None
    if scheduler is not None:
        try:
            import distributed  # noqa: F401  (the extra maresim[dask])
        except ImportError:
            raise InputError([f"scheduler = {scheduler!r}: needs Dask, which is not installed: pip install "
                              f"'maresim[dask]'"], source="sweep") from None
    base = load_mission(plan.mission_path)  # invalid input is refused before anything runs
    dispersed: tuple[str, ...] = ()
    if plan.dispersion_path is not None:
        from .dispersion import check_against, load_dispersion

        dispersion = load_dispersion(plan.dispersion_path)
        check_against(dispersion, base)
        dispersed = dispersion.paths
    if remote:
        probe_scheduler(scheduler, handshake_timeout)
    with using(out_dir) as folder:
        _check_folder(folder, plan, resume, base)
        done = completed_indices(folder.path) if resume else set()
        missing = plan.runs - len(done)
        requested = jobs or available_cores()
        batch_size = max(1, min(BATCH_SIZE, math.ceil(missing / (4 * requested)))) if missing else 1
        workers = max(1, min(requested, math.ceil(missing / batch_size)))  # never more workers than batches
        batches = _batches((index for index in range(plan.runs) if index not in done), batch_size)
        source = (_dask(plan, batches, scheduler, workers, handshake_timeout) if scheduler
                  else _local(plan, batches, workers))
        finished = failed = 0
        try:
            if progress:
                progress(0, missing)
            parts = folder.subfolder(PARTS_FOLDER) if missing else None
            for batch in source:
                _write_part(parts, batch)
                finished += len(batch)
                failed += sum(1 for row, _ in batch if row["status"] == "failed")
                if progress:
                    progress(finished, missing)
        finally:
            source.close()  # now, not when the traceback lets go of this frame: the workers end here
        table = merge_parts(folder, base, dispersed)
        write_sweep_summary(table, base, plan, folder, plots=plots)
        return SweepOutcome(out_dir=folder.path, runs=table.num_rows, computed=finished, failed=failed,
                            table_path=folder.path / RUNS_FILE)
