"""What a sweep tells: aggregate statistics, the pass rate against the mission's requirements, plots."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..mission.loading import LoadedMission  # noqa: E402

#: Scatter panels per row of pass_fail.png.
PANELS_PER_ROW = 4


def flown_statuses(loaded: LoadedMission) -> tuple[str, ...]:
    """Statuses of a run that flew its mission to the end: completed, or ended by max_time when the
    last leg has no end condition (it lasts to max_time by design). An abort or a failure never passes."""
    until = loaded.mission.legs[-1].until
    open_ended = all(value is None for value in (until.time, until.depth, until.arrived, until.laps))
    return ("completed", "time_limit") if open_ended else ("completed",)


def _statistics(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"count": 0}
    percentiles = np.percentile(finite, [5, 50, 95])
    return {"count": int(finite.size), "mean": float(finite.mean()), "std": float(finite.std()),
            "min": float(finite.min()), "p5": float(percentiles[0]), "p50": float(percentiles[1]),
            "p95": float(percentiles[2]), "max": float(finite.max())}


def requirement_columns(columns: list[str], name: str) -> list[str]:
    return [column for column in columns if column.startswith("leg") and column.endswith(f".{name}")]


def passes(table, requirements: dict[str, float], flown: tuple[str, ...]) -> np.ndarray:
    """Per run: flown to the end, and every leg's required figure present and within its bound."""
    status = np.asarray(table.column("status").to_pylist())
    passed = np.isin(status, flown)
    for name, bound in requirements.items():
        for column in requirement_columns(table.column_names, name):
            values = np.asarray(table.column(column).to_numpy(zero_copy_only=False), dtype=float)
            passed &= np.isfinite(values) & (values <= bound)
    return passed


def write_sweep_summary(table, loaded: LoadedMission, plan, out_dir: Path) -> Path:
    """Write sweep.json and the plots for the merged runs table."""
    requirements = dict(loaded.mission.requirements)
    status = table.column("status").to_pylist()
    passed = passes(table, requirements, flown_statuses(loaded))
    numeric = [name for name in table.column_names if name not in ("index", "seed", "status", "reason")]
    summary = {
        "mission": loaded.mission.name,
        "runs": table.num_rows,
        "seed": plan.seed,
        "dispersion": str(plan.dispersion_path) if plan.dispersion_path else None,
        "status": {name: status.count(name) for name in sorted(set(status))},
        "requirements": requirements,
        "pass_rate": float(passed.mean()) if table.num_rows else None,
        "failures": [{"index": index, "reason": reason} for index, state, reason in
                     zip(table.column("index").to_pylist(), status, table.column("reason").to_pylist())
                     if state == "failed"][:50],
        "statistics": {name: _statistics(np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float))
                       for name in numeric},
    }
    path = out_dir / "sweep.json"
    path.write_text(json.dumps(summary, indent=2, allow_nan=False))
    write_sweep_figures(table, requirements, passed, out_dir)
    return path


def write_sweep_figures(table, requirements: dict[str, float], passed: np.ndarray, out_dir: Path) -> list[Path]:
    """distributions.png (each required figure), pass_fail.png (against each dispersed value), paths.png."""
    columns = table.column_names
    required = [(name, column) for name in requirements for column in requirement_columns(columns, name)]
    if not required:  # no requirements: show the headline figures that exist
        headline = ("cross_track_rms", "radial_rms", "hold_rms", "depth_rms")
        required = [(name, column) for name in headline for column in requirement_columns(columns, name)][:4]
    written = []
    if required:
        figure = Figure(figsize=(4.5 * len(required), 3.6), constrained_layout=True)
        for i, (name, column) in enumerate(required):
            axis = figure.add_subplot(1, len(required), i + 1)
            values = np.asarray(table.column(column).to_numpy(zero_copy_only=False), dtype=float)
            values = values[np.isfinite(values)]
            if values.size:
                axis.hist(values, bins=min(30, max(5, values.size // 5)), color="tab:blue", alpha=0.8)
            if name in requirements:
                axis.axvline(requirements[name], color="tab:red", linestyle="--", label=f"requirement {requirements[name]:g}")
                axis.legend(fontsize=8)
            axis.set_title(column, fontsize=9)
            axis.set_xlabel(name)
            axis.set_ylabel("runs")
        written.append(out_dir / "distributions.png")
        figure.savefig(written[-1], dpi=100)
    dispersed = [name for name in columns if name.startswith("dispersed.")]
    if dispersed and required:
        _, column = required[0]
        metric = np.asarray(table.column(column).to_numpy(zero_copy_only=False), dtype=float)
        columns_count = min(PANELS_PER_ROW, len(dispersed))
        rows_count = -(-len(dispersed) // columns_count)
        figure = Figure(figsize=(4.2 * columns_count, 3.3 * rows_count), constrained_layout=True)
        figure.suptitle(f"{column} against each dispersed value (green: pass, red: fail)")
        for i, name in enumerate(dispersed):
            axis = figure.add_subplot(rows_count, columns_count, i + 1)
            values = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)
            axis.scatter(values[passed], metric[passed], s=10, color="tab:green", label="pass")
            axis.scatter(values[~passed], metric[~passed], s=14, color="tab:red", marker="x", label="fail")
            axis.set_xlabel(name.removeprefix("dispersed."), fontsize=8)
            axis.set_ylabel(column, fontsize=8)
            if i == 0:
                axis.legend(fontsize=8)
        written.append(out_dir / "pass_fail.png")
        figure.savefig(written[-1], dpi=100)
    paths = sorted((out_dir / "paths").glob("path-*.npy")) if (out_dir / "paths").exists() else []
    if paths:
        figure = Figure(figsize=(7, 7), constrained_layout=True)
        axis = figure.add_subplot(1, 1, 1)
        for path in paths:
            xy = np.load(path)
            axis.plot(xy[:, 1], xy[:, 0], linewidth=0.8, alpha=0.6)
        axis.set_xlabel("east y (m)")
        axis.set_ylabel("north x (m)")
        axis.set_title(f"plan view of {len(paths)} runs")
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(True, alpha=0.3)
        written.append(out_dir / "paths.png")
        figure.savefig(written[-1], dpi=100)
    return written
