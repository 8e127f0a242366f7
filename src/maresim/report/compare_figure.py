"""The figure of a comparison of trials with the model: measured and simulated overlaid, channel by channel,
as the paper's figs. 13-14, the restarts of the multiple-shooting windows marked (maresim.trials.compare)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import BinaryIO

import matplotlib
import matplotlib.lines

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

#: How each channel is drawn: its label and the factor from SI (angles and rates in degrees).
_DRAWN = {
    "x": ("north x (m)", 1.0), "y": ("east y (m)", 1.0), "z": ("depth z (m)", 1.0),
    "phi": ("roll phi (deg)", math.degrees(1.0)), "theta": ("pitch theta (deg)", math.degrees(1.0)),
    "psi": ("yaw psi (deg, unwrapped)", math.degrees(1.0)),
    "u": ("surge u (m/s)", 1.0), "v": ("sway v (m/s)", 1.0), "w": ("heave w (m/s)", 1.0),
    "p": ("roll rate p (deg/s)", math.degrees(1.0)), "q": ("pitch rate q (deg/s)", math.degrees(1.0)),
    "r": ("yaw rate r (deg/s)", math.degrees(1.0)),
}
#: The gap (s) drawn between two trials laid one after another on the time axis.
_GAP_FRACTION = 0.03


def plot_comparison(series: pd.DataFrame, window_starts: Mapping[str, np.ndarray], figures: pd.DataFrame,
                    title: str, file: BinaryIO | str) -> None:
    """Write a PNG of ``series`` (trial, channel, t, measured, simulated): one panel per channel, measured in
    black and simulated in colour, the trials one after another on the time axis (each from its own t), the
    windows' restarts (``window_starts``, by trial) dotted; each panel's title gives the channel's fit over
    all trials (``figures``, trial ``"all"``). psi is drawn unwrapped, the simulated heading beside the
    measured by their wrapped difference."""
    channels = list(dict.fromkeys(series["channel"]))
    trials = list(dict.fromkeys(series["trial"]))
    spans = {name: (float(series.loc[series["trial"] == name, "t"].min()),
                    float(series.loc[series["trial"] == name, "t"].max())) for name in trials}
    total = sum(end - start for start, end in spans.values())
    gap = _GAP_FRACTION * total if len(trials) > 1 else 0.0
    offsets, at = {}, 0.0
    for name in trials:
        offsets[name] = at - spans[name][0]
        at += spans[name][1] - spans[name][0] + gap
    columns = 3 if len(channels) > 4 else max(1, len(channels))
    rows = math.ceil(len(channels) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 2.6 * rows + 0.8), squeeze=False,
                                constrained_layout=True)
    figure.suptitle(title, fontsize=10, x=0.01, ha="left")
    fits = {row.channel: row.fit_percent for row in figures[figures["trial"] == "all"].itertuples()}
    for axis, channel in zip(axes.flat, channels):
        label, factor = _DRAWN.get(channel, (channel, 1.0))
        for index, name in enumerate(trials):
            part = series[(series["trial"] == name) & (series["channel"] == channel)]
            if part.empty:
                continue
            t = part["t"].to_numpy() + offsets[name]
            measured, simulated = part["measured"].to_numpy(), part["simulated"].to_numpy()
            if channel == "psi":
                unwrapped = np.unwrap(measured)
                simulated = unwrapped - (np.pi - np.mod(np.pi - (measured - simulated), 2.0 * np.pi))
                measured = unwrapped
            axis.plot(t, factor * measured, color="black", linewidth=1.0,
                      label="measured" if index == 0 else None)
            axis.plot(t, factor * simulated, color="tab:red", linewidth=1.0, linestyle="--",
                      label="simulated" if index == 0 else None)
            for start in np.asarray(window_starts.get(name, ()))[1:]:
                axis.axvline(start + offsets[name], color="tab:gray", linestyle=":", linewidth=0.8)
            if len(trials) > 1 and axis is axes.flat[0]:
                axis.annotate(f" {name}", (spans[name][0] + offsets[name], 0.97), xycoords=("data", "axes fraction"),
                              va="top", fontsize=8, color="tab:blue")
        if channel == "z":
            axis.invert_yaxis()
        fit = fits.get(channel, math.nan)
        axis.set_title(f"{channel}: fit {fit:.1f} %" if math.isfinite(fit) else f"{channel}: fit -", fontsize=9)
        axis.set_ylabel(label, fontsize=8)
        axis.set_xlabel("t (s)" if len(trials) == 1 else "t (s), trials one after another", fontsize=8)
        axis.grid(True, alpha=0.3)
        axis.tick_params(labelsize=7)
    for axis in list(axes.flat)[len(channels):]:
        axis.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    handles.append(matplotlib.lines.Line2D([], [], color="tab:gray", linestyle=":", linewidth=0.8))
    figure.legend(handles, [*labels, "window restart (from the measured state)"], loc="outside upper right",
                  ncols=3, fontsize=8, frameon=False)
    figure.savefig(file, dpi=100, format="png")
    plt.close(figure)
