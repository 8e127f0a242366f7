"""The paper's depth experiment (missions/paper/vertical.toml) in a sea state (issue 24): its measures and figure.

The paper's authors put the noise of the measured depth and pitch in their sea trial down to the waves and wind
near the surface; ``maresim reproduce`` flies experiment A again with SEA_STATE added to its mission and draws
the measured depth and pitch beside the calm-water run (:func:`sea_state_figure`), with the depth error RMS of
each (:func:`depth_keeping`).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from .experiments import DEPTH_STEADY_AFTER, PITCH_FINAL_AFTER

#: The sea the depth experiment is flown in: a JONSWAP sea of 0.5 m significant height, peak period 4 s (a
#: moderate wind sea, sea state 3), going north-east with cos^2s spreading s = 2, 64 components.
SEA_STATE = {"spectrum": "jonswap", "significant_height": 0.5, "peak_period": 4.0, "gamma": 3.3,
             "direction_deg": 45.0, "spreading": 2.0, "components": 64}


def _hold_window(flown) -> np.ndarray:
    """The ticks from DEPTH_STEADY_AFTER after the dive (leg 0) to the end, as experiments.vertical_figures."""
    return flown.log.t >= flown.legs[1].start_time + DEPTH_STEADY_AFTER


def _settled_pitch(flown) -> np.ndarray:
    """The ticks of the pitch steps (legs 1 on) from PITCH_FINAL_AFTER into each: the pitch held, not stepping."""
    t, keep = flown.log.t, np.zeros(flown.log.t.size, dtype=bool)
    for leg in flown.legs[1:]:
        end = leg.end_time if leg.end_time is not None and math.isfinite(leg.end_time) else math.inf
        keep |= (t >= leg.start_time + PITCH_FINAL_AFTER) & (t < end)
    return keep


def depth_keeping(flown) -> dict[str, float]:
    """The depth held after the dive: the RMS of the measured depth's error (``z_meas`` where logged, else ``z``:
    what the controllers hold), of the true depth's, and of the pitch's error with each step settled (deg)."""
    log = flown.log
    window, settled = _hold_window(flown), _settled_pitch(flown)
    depth = float(log["z_ref"][window][0])
    measured = log["z_meas"] if "z_meas" in log.columns else log["z"]
    return {
        "measured_depth_rms": float(np.sqrt(np.mean((measured[window] - depth) ** 2))),
        "true_depth_rms": float(np.sqrt(np.mean((log["z"][window] - depth) ** 2))),
        "pitch_rms_deg": float(np.degrees(np.sqrt(np.mean((log["theta"][settled] - log["theta_ref"][settled]) ** 2)))),
    }


def sea_state_label(waves: dict = SEA_STATE) -> str:
    return (f"{waves['spectrum']} Hs = {waves['significant_height']:g} m, Tp = {waves['peak_period']:g} s, "
            f"going to {waves['direction_deg']:g} deg")


def sea_state_figure(calm, in_waves, waves: dict = SEA_STATE) -> Figure:
    """The measured depth and pitch of the depth experiment in calm water and in ``waves`` (the true depth in
    waves thin), the depth error RMS of each in the legend."""
    figure = Figure(figsize=(11, 7.2), constrained_layout=True)
    figure.suptitle(f"Experiment A (figs. 13-14) in calm water and in waves ({sea_state_label(waves)})")
    depth_axis, pitch_axis = figure.subplots(2, 1, sharex=True)
    for flown, name, color in ((calm, "calm water", "tab:blue"), (in_waves, "waves", "tab:red")):
        log, figures = flown.log, depth_keeping(flown)
        measured = log["z_meas"] if "z_meas" in log.columns else log["z"]
        depth_axis.plot(log.t, measured, color=color, linewidth=1.0,
                        label=f"{name}: measured depth (RMS error {figures['measured_depth_rms'] * 100:.1f} cm)")
        if flown is in_waves:
            depth_axis.plot(log.t, log["z"], color="tab:orange", linewidth=0.7,
                            label=f"waves: true depth (RMS error {figures['true_depth_rms'] * 100:.1f} cm)")
        pitch_axis.plot(log.t, np.degrees(log["theta"]), color=color, linewidth=1.0,
                        label=f"{name} (settled RMS error {figures['pitch_rms_deg']:.2f} deg)")
    depth_axis.plot(calm.log.t, calm.log["z_ref"], color="black", linestyle=":", linewidth=1.2, label="z_ref")
    pitch_axis.plot(calm.log.t, np.degrees(calm.log["theta_ref"]), color="black", linestyle=":", linewidth=1.2,
                    label="\u03b8_ref")
    depth_axis.invert_yaxis()
    depth_axis.set_ylabel("depth (m), axis points down")
    depth_axis.set_title("depth as the pressure gauge reads it (the controllers hold it), and the true depth", fontsize=10)
    pitch_axis.set_ylabel("pitch \u03b8 (deg)")
    pitch_axis.set_xlabel("t (s)")
    for axis, where in ((depth_axis, "lower right"), (pitch_axis, "lower left")):
        axis.grid(True, alpha=0.3)
        axis.legend(loc=where, fontsize=8)
    return figure
