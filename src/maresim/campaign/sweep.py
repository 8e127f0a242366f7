"""Monte Carlo sweeps: N seeded runs of a mission, dispersed, on local processes or a Dask cluster.

Run k of a sweep with seed S takes the k-th child of ``numpy.random.SeedSequence(S).spawn(N)``; that
child gives both the run's mission seed (every sensor stream of the run) and the generator that draws
its dispersed values. So run k is the same alone (``maresim run --sweep-run k``) as inside the sweep,
on any number of workers, in any order.

Results stream to disk: every finished batch of rows is written as its own Parquet part (written
to a temporary name, then renamed, so a part is whole or absent). An interrupted sweep keeps every
part; ``resume`` computes only the missing runs. At the end the parts are merged into
``runs.parquet``, one row per run sorted by index, and the parts are removed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from ..errors import InputError, MaresimError
from ..mission.loading import LoadedMission, load_mission

#: Columns every row has, before the dispersed values and the metrics.
BASE_COLUMNS = ("index", "seed", "status", "reason")
#: How many runs a worker task flies before it hands its rows back.
BATCH_SIZE = 8
#: Path samples kept per run for the overlay plot, and how many runs keep theirs.
PATH_POINTS, PATH_RUNS = 200, 40
PARTS_FOLDER = "runs.parts"


@dataclasses.dataclass(frozen=True, slots=True)
class SweepPlan:
    """What to fly: a mission file, an optional dispersion file, how many runs and the sweep's seed."""

    mission_path: Path
    runs: int
    seed: int
    dispersion_path: Path | None = None

    def __post_init__(self) -> None:
        problems = []
        if self.runs < 1:
            problems.append(f"runs = {self.runs!r}: must be >= 1")
        if self.seed < 0:
            problems.append(f"seed = {self.seed!r}: must be >= 0")
        if problems:
            raise InputError(problems, source="sweep")


def run_seed_sequence(plan: SweepPlan, index: int) -> np.random.SeedSequence:
    if not 0 <= index < plan.runs:
        raise InputError([f"sweep run = {index!r}: must be in [0, {plan.runs - 1}] (the sweep has {plan.runs} runs)"])
    return np.random.SeedSequence(plan.seed).spawn(plan.runs)[index]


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

    values = draw(dispersion, np.random.default_rng(child.spawn(1)[0]))
    return mission_seed, values, apply(seeded, values)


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
    """Fly run ``index``; a run that fails is a row with its status and reason, never an exception."""
    from ..sim.mission_run import fly, summary_of
    from .dispersion import column_name

    row: dict = {"index": index}
    try:
        mission_seed, values, loaded = sweep_run(plan, index, base, dispersion)
        row["seed"] = mission_seed
        row.update({f"dispersed.{column_name(name)}": float(value) for name, value in values.items()})
        result = fly(loaded)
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


def _batches(indices: list[int], size: int) -> list[list[int]]:
    return [indices[i:i + size] for i in range(0, len(indices), size)]


def _write_part(folder: Path, batch: list[tuple[dict, np.ndarray | None]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder.mkdir(parents=True, exist_ok=True)
    for row, path in batch:  # paths first: a part on disk implies its paths are whole
        if path is not None:
            temporary = folder / f".path-{row['index']:07d}.tmp.npy"
            np.save(temporary, path)
            os.replace(temporary, folder / f"path-{row['index']:07d}.npy")
    first = min(row["index"] for row, _ in batch)
    rows = [row for row, _ in batch]
    columns = sorted({key for row in rows for key in row})
    table = pa.table({name: [row.get(name) for row in rows] for name in columns})
    temporary = folder / f".part-{first:07d}.tmp"
    pq.write_table(table, temporary)
    os.replace(temporary, folder / f"part-{first:07d}.parquet")


def completed_indices(out_dir: Path) -> set[int]:
    """Indices already in runs.parquet or in its parts (what ``resume`` skips)."""
    import pyarrow.parquet as pq

    done: set[int] = set()
    if (out_dir / "runs.parquet").exists():
        done.update(pq.read_table(out_dir / "runs.parquet", columns=["index"]).column("index").to_pylist())
    for part in sorted((out_dir / PARTS_FOLDER).glob("part-*.parquet")) if (out_dir / PARTS_FOLDER).exists() else []:
        done.update(pq.read_table(part, columns=["index"]).column("index").to_pylist())
    return done


def merge_parts(out_dir: Path, plan: SweepPlan):
    """Merge runs.parquet and the parts into runs.parquet (sorted by index); returns the table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = []
    if (out_dir / "runs.parquet").exists():
        tables.append(pq.read_table(out_dir / "runs.parquet"))
    parts_folder = out_dir / PARTS_FOLDER
    parts = sorted(parts_folder.glob("part-*.parquet")) if parts_folder.exists() else []
    tables.extend(pq.read_table(part) for part in parts)
    table = pa.concat_tables(tables, promote_options="default")
    table = table.sort_by("index")
    indices = table.column("index").to_pylist()
    if len(indices) != len(set(indices)):
        raise MaresimError(f"{out_dir}: runs.parquet and its parts hold some runs twice")
    ordered = [name for name in BASE_COLUMNS if name in table.column_names]
    ordered += sorted(name for name in table.column_names if name.startswith("dispersed."))
    ordered += sorted(name for name in table.column_names if name not in ordered)
    table = table.select(ordered)
    pq.write_table(table, out_dir / ".runs.parquet.tmp")
    os.replace(out_dir / ".runs.parquet.tmp", out_dir / "runs.parquet")
    paths_folder = out_dir / "paths"
    paths_folder.mkdir(exist_ok=True)
    for path in parts_folder.glob("path-*.npy") if parts_folder.exists() else []:
        os.replace(path, paths_folder / path.name)
    for part in parts:
        part.unlink()
    for leftover in parts_folder.glob(".*.tmp*") if parts_folder.exists() else []:
        leftover.unlink()  # a write the kill interrupted; its run is flown again
    if parts_folder.exists() and not any(parts_folder.iterdir()):
        parts_folder.rmdir()
    return table


def _local(plan: SweepPlan, batches: list[list[int]], jobs: int) -> Iterator[list]:
    if jobs == 1:
        for batch in batches:
            yield fly_batch(plan, batch)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(fly_batch, plan, batch) for batch in batches]
        for future in as_completed(futures):
            yield future.result()


def _dask(plan: SweepPlan, batches: list[list[int]], scheduler: str) -> Iterator[list]:
    from distributed import Client, LocalCluster, as_completed as dask_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="10s")
    try:
        futures = [client.submit(fly_batch, plan, batch, pure=False) for batch in batches]
        for future in dask_completed(futures):
            yield future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclasses.dataclass(frozen=True, slots=True)
class SweepOutcome:
    out_dir: Path
    runs: int
    computed: int
    failed: int
    table_path: Path


def run_sweep(plan: SweepPlan, out_dir: Path, *, jobs: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress: Callable[[int, int], None] | None = None) -> SweepOutcome:
    """Fly every run of ``plan`` not yet done and write runs.parquet, sweep.json and the plots."""
    from .summary import write_sweep_summary

    base = load_mission(plan.mission_path)  # invalid input is refused before anything runs
    if plan.dispersion_path is not None:
        from .dispersion import check_against, load_dispersion

        check_against(load_dispersion(plan.dispersion_path), base)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not resume and ((out_dir / "runs.parquet").exists() or (out_dir / PARTS_FOLDER).exists()):
        raise InputError([f"{out_dir} already holds a sweep; use --resume to complete it or choose another --out"])
    done = completed_indices(out_dir) if resume else set()
    missing = [index for index in range(plan.runs) if index not in done]
    workers = jobs or os.cpu_count() or 1
    batch_size = max(1, min(BATCH_SIZE, math.ceil(len(missing) / (4 * workers)) if missing else 1))
    batches = _batches(missing, batch_size)
    source: Iterable[list] = _dask(plan, batches, scheduler) if scheduler else _local(plan, batches, workers)
    finished = 0
    failed = 0
    if progress:
        progress(0, len(missing))
    for batch in source:
        _write_part(out_dir / PARTS_FOLDER, batch)
        finished += len(batch)
        failed += sum(1 for row, _ in batch if row["status"] == "failed")
        if progress:
            progress(finished, len(missing))
    table = merge_parts(out_dir, plan)
    write_sweep_summary(table, base, plan, out_dir)
    return SweepOutcome(out_dir=out_dir, runs=table.num_rows, computed=finished, failed=failed,
                        table_path=out_dir / "runs.parquet")
