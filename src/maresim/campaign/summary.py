"""What a sweep tells: aggregate statistics, the pass rate against the mission's requirements, plots."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..mission.loading import LoadedMission  # noqa: E402
from ..output_folder import OutputFolder, using  # noqa: E402
from .sweep_folder import BASE_COLUMNS, JUDGED_COLUMNS, PATHS_FOLDER, SUMMARY_FILE  # noqa: E402

#: Scatter panels per row of pass_fail.png (each requirement starts a new row).
PANELS_PER_ROW = 4
#: Columns of runs.parquet that are not figures (no statistics).
LABEL_COLUMNS = BASE_COLUMNS + JUDGED_COLUMNS
#: Figures shown when the mission has no requirements.
HEADLINE_FIGURES = ("cross_track_rms", "radial_rms", "hold_rms", "depth_rms")


def flown_statuses(loaded: LoadedMission) -> tuple[str, ...]:
    """Statuses of a run that flew its mission to the end: completed, or ended by max_time when the
    last leg has no end condition (it lasts to max_time by design). An abort or a failure never passes."""
    until = loaded.mission.legs[-1].until
    open_ended = all(value is None for value in (until.time, until.depth, until.arrived, until.laps))
    return ("completed", "time_limit") if open_ended else ("completed",)


def _moments(finite: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Mean, standard deviation and 5/50/95th percentiles of finite values, without overflow."""
    with np.errstate(over="ignore", invalid="ignore"):
        mean, std, percentiles = finite.mean(), finite.std(), np.percentile(finite, [5, 50, 95])
        if np.isfinite(mean) and np.isfinite(std) and np.all(np.isfinite(percentiles)):
            return float(mean), float(std), percentiles
    # sums, squares or differences overflowed (values near 1e308): the same figures on the values
    # scaled into [-1, 1], where none can, scaled back (each is at most the largest magnitude)
    scale = float(np.abs(finite).max())
    scaled = finite / scale
    return float(scaled.mean() * scale), float(scaled.std() * scale), np.percentile(scaled, [5, 50, 95]) * scale


def _statistics(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"count": 0}
    mean, std, percentiles = _moments(finite)
    return {"count": int(finite.size), "mean": mean, "std": std,
            "min": float(finite.min()), "p5": float(percentiles[0]), "p50": float(percentiles[1]),
            "p95": float(percentiles[2]), "max": float(finite.max())}


def requirement_columns(columns: list[str], name: str) -> list[str]:
    return [column for column in columns if column.startswith("leg") and column.endswith(f".{name}")]


def _floats(table, column: str) -> np.ndarray:
    return np.asarray(table.column(column).to_numpy(zero_copy_only=False), dtype=float)


def met(table, name: str, bound: float) -> np.ndarray:
    """Per run: every leg's figure ``name`` present (finite) and within ``bound``."""
    within = np.ones(table.num_rows, dtype=bool)
    for column in requirement_columns(table.column_names, name):
        values = _floats(table, column)
        within &= np.isfinite(values) & (values <= bound)
    return within


def judge(table, requirements: dict[str, float], flown: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """Per run: whether it passed (flown to its end and every requirement met), and the requirements it
    did not meet, comma-separated in the mission's order ('' when none)."""
    status = np.asarray(table.column("status").to_pylist(), dtype=object)
    unmet = {name: ~met(table, name, bound) for name, bound in requirements.items()}
    failed = [",".join(name for name, missed in unmet.items() if missed[row]) for row in range(table.num_rows)]
    passed = np.isin(status, flown) & np.array([not names for names in failed], dtype=bool)
    return passed, failed


def passes(table, requirements: dict[str, float], flown: tuple[str, ...]) -> np.ndarray:
    """Per run: flown to the end, and every leg's required figure present and within its bound."""
    return judge(table, requirements, flown)[0]


def write_sweep_summary(table, loaded: LoadedMission, plan, out_dir: Path | OutputFolder, *,
                        plots: bool = True) -> Path:
    """Write sweep.json and the plots (without ``plots``: none) for the merged runs table (judged: it has the
    ``passed`` column)."""
    requirements = dict(loaded.mission.requirements)
    status = table.column("status").to_pylist()
    passed = np.asarray(table.column("passed").to_pylist(), dtype=bool)
    numeric = [name for name in table.column_names if name not in LABEL_COLUMNS]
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
        "statistics": {name: _statistics(_floats(table, name)) for name in numeric},
    }
    grid = ()
    if plan.dispersion_path is not None:
        from .dispersion import load_dispersion

        grid = load_dispersion(plan.dispersion_path).grid
        summary["grid"] = {path: list(points) for path, points in grid}
    with using(out_dir) as folder:
        path = folder.write_text(SUMMARY_FILE, json.dumps(summary, indent=2, allow_nan=False))
        if not plots:
            return path
        write_sweep_figures(table, requirements, passed, folder)
        figure = envelope_figure(table, requirements, passed, grid) if 1 <= len(grid) <= 2 else None
        if figure is not None:
            folder.write(ENVELOPE_FILE, lambda file: figure.savefig(file, format="png", dpi=100))
    return path


#: The envelope map of a grid sweep (one or two grid parameters).
ENVELOPE_FILE = "envelope.png"
#: The plots of every sweep (write_sweep_figures): each required figure's histogram, each against the dispersed
#: values, the first runs' paths.
SWEEP_FIGURES = ("distributions.png", "pass_fail.png", "paths.png")


def _per_point(values: np.ndarray, coordinates: list[np.ndarray], grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, min, max) of ``values`` over the repeats of each grid point, shaped as the grid (NaN-aware;
    NaN where no repeat has a value)."""
    shape = tuple(len(points) for _, points in grid)
    mean, low, high = (np.full(shape, np.nan) for _ in range(3))
    for index in np.ndindex(*shape):
        here = np.ones(values.size, dtype=bool)
        for axis, (_, points) in enumerate(grid):
            here &= coordinates[axis] == points[index[axis]]
        finite = values[here & np.isfinite(values)]
        if finite.size:
            mean[index], low[index], high[index] = finite.mean(), finite.min(), finite.max()
    return mean, low, high


def envelope_figure(table, requirements: dict[str, float], passed: np.ndarray, grid) -> Figure | None:
    """envelope.png: over a grid of two parameters, a heat map of each required figure (the mean over the
    repeats, the worst leg of each run; the requirement's bound as a contour) and of the pass fraction; over
    one parameter, each as a line with the spread (min to max) of the repeats and the bound dashed."""
    from .dispersion import column_name

    coordinates = [_floats(table, f"dispersed.{column_name(path)}") for path, _ in grid]
    names = list(requirements) or [name for name in HEADLINE_FIGURES if requirement_columns(table.column_names, name)]
    panels = [(name, worst(table, name), requirements.get(name)) for name in names]
    panels.append(("pass fraction", passed.astype(float), None))
    figure = Figure(figsize=(4.6 * len(panels), 4.0), layout="constrained")
    labels = [column_name(path) for path, _ in grid]
    for number, (name, values, bound) in enumerate(panels):
        axis = figure.add_subplot(1, len(panels), number + 1)
        mean, low, high = _per_point(values, coordinates, grid)
        if len(grid) == 1:
            points = np.asarray(grid[0][1])
            axis.fill_between(points, low, high, alpha=0.3, label="spread of the repeats")
            axis.plot(points, mean, marker="o", label="mean")
            if bound is not None:
                axis.axhline(bound, color="crimson", linestyle="--", label=f"requirement {bound:g}")
            axis.set_xlabel(labels[0])
            axis.set_ylabel(name)
            axis.legend(fontsize=7)
        else:
            xs, ys = np.asarray(grid[1][1]), np.asarray(grid[0][1])
            shown = np.ma.masked_invalid(mean)
            image = axis.pcolormesh(_edges(xs), _edges(ys), shown, shading="flat",
                                    cmap="RdYlGn" if bound is None else "viridis_r",
                                    vmin=0.0 if bound is None else None, vmax=1.0 if bound is None else None)
            figure.colorbar(image, ax=axis, shrink=0.85)
            level = bound if bound is not None else 0.5
            finite = mean[np.isfinite(mean)]
            if len(xs) > 1 and len(ys) > 1 and finite.size and finite.min() < level < finite.max():
                filled = np.where(np.isfinite(mean), mean, finite.max())
                axis.contour(xs, ys, filled, levels=[level], colors="crimson", linewidths=2.0)
            axis.set_xlabel(labels[1])
            axis.set_ylabel(labels[0])
        caption = f"{name} (requirement {bound:g})" if bound is not None else name
        axis.set_title(caption if len(grid) == 1 or bound is None else f"{caption}, mean of the repeats", fontsize=9)
    return figure


def _edges(points: np.ndarray) -> np.ndarray:
    """Cell edges around grid points (midpoints; half a step beyond the ends; +-0.5 for a single point)."""
    if points.size == 1:
        return np.array([points[0] - 0.5, points[0] + 0.5])
    middle = 0.5 * (points[1:] + points[:-1])
    return np.concatenate([[2 * points[0] - middle[0]], middle, [2 * points[-1] - middle[-1]]])


def worst(table, name: str) -> np.ndarray:
    """Per run: the largest of its legs' figures ``name``, the one that decides the requirement (NaN when
    no leg has a value)."""
    columns = requirement_columns(table.column_names, name)
    if not columns:
        return np.full(table.num_rows, np.nan)
    return np.fmax.reduce(np.vstack([_floats(table, column) for column in columns]), axis=0)


def _spans(values: np.ndarray) -> bool:
    """Whether finite values can be drawn on one axis (their range must be a finite float itself)."""
    finite = values[np.isfinite(values)]
    with np.errstate(over="ignore"):
        return finite.size > 0 and bool(np.isfinite(finite.max() - finite.min()))


def _shown_figures(table, requirements: dict[str, float]) -> list[str]:
    """The figures the plots show: every requirement the runs report, else the headline figures."""
    shown = [name for name in requirements if requirement_columns(table.column_names, name)]
    return shown or [name for name in HEADLINE_FIGURES if requirement_columns(table.column_names, name)]


def distributions_figure(table, requirements: dict[str, float]) -> Figure | None:
    """A histogram of every leg's value of each shown figure, with its requirement's bound."""
    required = [(name, column) for name in _shown_figures(table, requirements)
                for column in requirement_columns(table.column_names, name)]
    if not required:
        return None
    figure = Figure(figsize=(4.5 * len(required), 3.6), constrained_layout=True)
    for i, (name, column) in enumerate(required):
        axis = figure.add_subplot(1, len(required), i + 1)
        values = _floats(table, column)
        values = values[np.isfinite(values)]
        if _spans(values):
            axis.hist(values, bins=min(30, max(5, values.size // 5)), color="tab:blue", alpha=0.8)
        elif values.size:
            axis.text(0.5, 0.5, "values too far apart to draw", ha="center", transform=axis.transAxes)
        if name in requirements:
            axis.axvline(requirements[name], color="tab:red", linestyle="--", label=f"requirement {requirements[name]:g}")
            axis.legend(fontsize=8)
        axis.set_title(column, fontsize=9)
        axis.set_xlabel(name)
        axis.set_ylabel("runs")
    return figure


def pass_fail_figure(table, requirements: dict[str, float], passed: np.ndarray) -> Figure | None:
    """For each shown figure (every requirement), a block of panels: the run's worst leg against each
    dispersed value, green when the run passed, red when not, the bound dashed."""
    dispersed = [name for name in table.column_names if name.startswith("dispersed.")]
    shown = _shown_figures(table, requirements)
    if not dispersed or not shown:
        return None
    per_row = min(PANELS_PER_ROW, len(dispersed))
    rows_each = -(-len(dispersed) // per_row)
    figure = Figure(figsize=(4.2 * per_row, 3.3 * rows_each * len(shown)), constrained_layout=True)
    figure.suptitle("each requirement's worst leg against each dispersed value "
                    "(green: the run passed, red: it did not; dashed: the bound)")
    for block, name in enumerate(shown):
        metric = worst(table, name)
        label = f"{name} (worst leg)"
        for i, column in enumerate(dispersed):
            axis = figure.add_subplot(rows_each * len(shown), per_row, block * rows_each * per_row + i + 1)
            values = _floats(table, column)
            if _spans(values) and (_spans(metric) or not np.isfinite(metric).any()):
                axis.scatter(values[passed], metric[passed], s=10, color="tab:green", label="pass")
                axis.scatter(values[~passed], metric[~passed], s=14, color="tab:red", marker="x", label="fail")
            else:
                axis.text(0.5, 0.5, "values too far apart to draw", ha="center", transform=axis.transAxes)
            if name in requirements:
                axis.axhline(requirements[name], color="tab:red", linestyle="--", linewidth=0.8)
            axis.set_xlabel(column.removeprefix("dispersed."), fontsize=8)
            axis.set_ylabel(label, fontsize=8)
            if i == 0:
                bound = f" <= {requirements[name]:g}" if name in requirements else ""
                axis.set_title(f"{name}{bound}", fontsize=10, loc="left")
    return figure


def paths_figure(paths: list[Path]) -> Figure | None:
    """The plan views of the runs that kept their paths."""
    if not paths:
        return None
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
    return figure


def write_sweep_figures(table, requirements: dict[str, float], passed: np.ndarray,
                        out_dir: Path | OutputFolder) -> list[Path]:
    """distributions.png (each required figure), pass_fail.png (against each dispersed value), paths.png."""
    with using(out_dir) as folder:
        paths_folder = folder.path / PATHS_FOLDER
        paths = sorted(paths_folder.glob("path-*.npy")) if paths_folder.is_dir() else []
        figures = dict(zip(SWEEP_FIGURES, (distributions_figure(table, requirements),
                                           pass_fail_figure(table, requirements, passed), paths_figure(paths))))
        return [folder.write(name, lambda file, figure=figure: figure.savefig(file, format="png", dpi=100))
                for name, figure in figures.items() if figure is not None]
