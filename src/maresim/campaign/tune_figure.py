"""tune.png: the optimisation history, and each requirement's figure over the held-out runs, shipped against
tuned gains."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..mission.loading import LoadedMission  # noqa: E402
from .tune_objective import figure_values, worst_decile  # noqa: E402


def tune_figure(record: dict, tables: dict, shipped: LoadedMission, tuned: LoadedMission) -> Figure:
    """Left: each trial's objective and the best so far. Then one panel per requirement (or the objective's
    figure): the held-out runs' worst-leg figure, sorted, with the shipped and the tuned gains, their worst
    deciles marked and the requirement's bound dashed."""
    names = list(record["held_out"]["worst_decile"])
    figure = Figure(figsize=(5.0 * (1 + len(names)), 4.0), layout="constrained")
    axis = figure.add_subplot(1, 1 + len(names), 1)
    history = [(trial["number"], trial["value"]) for trial in record["trials"]["history"] if trial["value"] is not None]
    if history:
        numbers, values = np.array(history, dtype=float).T
        axis.plot(numbers, values, "o", color="tab:blue", markersize=4, label="trial")
        axis.step(numbers, np.minimum.accumulate(values), where="post", color="tab:green", label="best so far")
        axis.axhline(record["held_out"]["value"], color="tab:orange", linestyle="--",
                     label=f"best, held-out seeds ({record['held_out']['value']:.3g})")
        axis.axhline(record["shipped"]["value"], color="tab:red", linestyle=":",
                     label=f"shipped, held-out seeds ({record['shipped']['value']:.3g})")
        if values.max() > 20 * max(values.min(), 1e-12):
            axis.set_yscale("log")
    axis.set_xlabel("trial")
    axis.set_ylabel(f"objective ({record['objective']})")
    axis.set_title(f"{record['mission']}: {len(history)} trials of {record['runs']} runs", fontsize=9)
    axis.legend(fontsize=7)
    requirements = dict(shipped.mission.requirements)
    for number, name in enumerate(names):
        axis = figure.add_subplot(1, 1 + len(names), number + 2)
        for label, table, loaded, color in (("shipped", tables["shipped"], shipped, "tab:red"),
                                            ("tuned", tables["tuned"], tuned, "tab:green")):
            values = np.sort(figure_values(table, loaded, name))
            finite = values[np.isfinite(values)]
            share = np.arange(1, values.size + 1) / values.size
            axis.plot(values[np.isfinite(values)], share[np.isfinite(values)], drawstyle="steps-post", color=color,
                      label=f"{label}: worst decile {worst_decile(values):.3g}"
                            + (f" ({values.size - finite.size} not flown)" if finite.size < values.size else ""))
        if name in requirements:
            axis.axvline(requirements[name], color="black", linestyle="--", linewidth=0.8,
                         label=f"requirement {requirements[name]:g}")
        axis.axhline(0.9, color="grey", linewidth=0.5)
        axis.set_xlabel(f"{name} (worst leg of each run)")
        axis.set_ylabel("share of the held-out runs at or below")
        axis.set_title(f"{name} over {values.size} held-out runs", fontsize=9)
        axis.legend(fontsize=7)
    return figure
