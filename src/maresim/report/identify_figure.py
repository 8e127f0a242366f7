"""The figure of an identification (maresim.trials.identify): the fit of every trial's channels before and
after, and each parameter's 95 % interval against its initial value."""

from __future__ import annotations

import math
from typing import Any, BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: Fits below this (%) are drawn at it: a channel the model misses by far would squash the others.
_LOWEST_FIT = -50.0


def plot_identification(found: Any, file: BinaryIO | str) -> None:
    """Write a PNG: left, fit % per trial and channel before (grey) and after (blue); right, each parameter's
    estimate and 95 % interval divided by its initial value (1 = unchanged), flagged ones in red."""
    labels, before, after = [], [], []
    for trial, entry in found.fit_after["trials"].items():
        for channel, figures in entry["channels"].items():
            first = found.fit_before["trials"][trial]["channels"][channel]["fit_percent"]
            if figures["fit_percent"] is None:  # a constant channel: no spread to explain
                continue
            first = _LOWEST_FIT if first is None else first
            labels.append(f"{trial}: {channel}")
            before.append(max(first, _LOWEST_FIT))
            after.append(max(figures["fit_percent"], _LOWEST_FIT))
    frame = found.parameters
    figure, (fits, intervals) = plt.subplots(1, 2, figsize=(13, max(4.0, 0.28 * max(len(labels), len(frame)) + 1.5)))
    rows = np.arange(len(labels))
    fits.barh(rows - 0.2, before, height=0.4, color="0.65", label="before (initial vehicle)")
    fits.barh(rows + 0.2, after, height=0.4, color="tab:blue", label="after (identified)")
    fits.set_yticks(rows, labels, fontsize=7)
    fits.invert_yaxis()
    fits.set_xlabel(f"fit % = 100 (1 - |y - y_sim| / |y - mean y|), window starts fitted (drawn from {_LOWEST_FIT:g})")
    fits.set_xlim(_LOWEST_FIT, 100.0)
    fits.legend(loc="lower left", fontsize=8)
    fits.grid(axis="x", alpha=0.3)
    rows = np.arange(len(frame))
    for row, (name, item) in enumerate(frame.iterrows()):
        size = item.initial if item.initial != 0.0 else 1.0
        colour = "tab:red" if item.flagged else "tab:blue"
        low, high = item.ci95_low / size, item.ci95_high / size
        centre = item.estimate / size
        if math.isfinite(low) and math.isfinite(high):
            low, high = min(low, high), max(low, high)
            intervals.plot([low, high], [row, row], color=colour, linewidth=3, solid_capstyle="butt")
        intervals.plot(centre, row, "o", color=colour)
    intervals.axvline(1.0, color="0.3", linestyle=":", label="initial value")
    intervals.set_yticks(rows, [f"{name}{' (flagged)' if flagged else ''}" for name, flagged
                                in zip(frame.index, frame["flagged"])], fontsize=8)
    intervals.invert_yaxis()
    intervals.set_xlabel("estimate / initial value, with its 95 % interval")
    # above the axes, outside the data: inside, it hid the last parameter's interval
    intervals.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False, borderaxespad=0.2)
    intervals.grid(axis="x", alpha=0.3)
    figure.suptitle(f"maresim identify: {', '.join(found.trials)} ({found.window:g} s windows)", fontsize=10)
    figure.tight_layout()
    figure.savefig(file, format="png", dpi=110)
    plt.close(figure)
