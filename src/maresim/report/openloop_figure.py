"""The figure of an open-loop run: path, depth, attitude, velocities and thrusts against time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.vehicle import THRUSTER_NAMES  # noqa: E402
from ..sim.log import TickLog  # noqa: E402


def _time_panel(axis, t: np.ndarray, series: dict[str, np.ndarray], ylabel: str, title: str) -> None:
    for label, values in series.items():
        axis.plot(t, values, label=label)
    axis.set_xlabel("t (s)")
    axis.set_ylabel(ylabel)
    axis.set_title(title)
    axis.legend(loc="best")
    axis.grid(True, alpha=0.3)


def plot_open_loop(log: TickLog, max_force: np.ndarray, title: str, path: Path) -> Path:
    """Write a 2 x 3 panel PNG of an open-loop run and return its path."""
    t = log.t
    figure, axes = plt.subplots(2, 3, figsize=(15, 8.5), constrained_layout=True)
    figure.suptitle(title)

    plan = axes[0, 0]
    plan.plot(log["y"], log["x"], color="tab:blue")
    plan.plot(log["y"][0], log["x"][0], "o", color="tab:green", label="start")
    plan.plot(log["y"][-1], log["x"][-1], "s", color="tab:red", label="end")
    plan.set_xlabel("east y (m)")
    plan.set_ylabel("north x (m)")
    plan.set_title("plan view")
    plan.set_aspect("equal", adjustable="datalim")
    plan.legend(loc="best")
    plan.grid(True, alpha=0.3)

    depth = axes[0, 1]
    depth.plot(t, log["z"], color="tab:blue")
    depth.invert_yaxis()
    depth.set_xlabel("t (s)")
    depth.set_ylabel("depth z (m)")
    depth.set_title("depth (axis points down)")
    depth.grid(True, alpha=0.3)

    yaw = np.degrees(np.unwrap(log["psi"]))
    _time_panel(axes[0, 2], t, {"roll": np.degrees(log["phi"]), "pitch": np.degrees(log["theta"]), "yaw": yaw},
                "angle (deg)", "attitude (yaw unwrapped)")
    _time_panel(axes[1, 0], t, {name: log[name] for name in ("u", "v", "w")},
                "velocity relative to water (m/s)", "linear velocities")
    _time_panel(axes[1, 1], t, {name: np.degrees(log[name]) for name in ("p", "q", "r")},
                "angular rate (deg/s)", "angular rates")

    thrust = axes[1, 2]
    for index, name in enumerate(THRUSTER_NAMES):
        line, = thrust.plot(t, log[f"f_{name}"], label=f"{name} applied")
        thrust.plot(t, log[f"f_{name}_cmd"], linestyle=":", color=line.get_color())
    limit = float(np.max(max_force))
    for sign in (-1, 1):
        thrust.axhline(sign * limit, color="black", linestyle="--", linewidth=0.8)
    thrust.text(t[0], limit, f" limit +-{limit:g} N", va="bottom", fontsize=8)
    thrust.set_ylim(-1.15 * limit, 1.15 * limit)
    thrust.set_xlabel("t (s)")
    thrust.set_ylabel("thrust (N); dotted: commanded")
    thrust.set_title("thrusters")
    thrust.legend(loc="lower left", fontsize=8)
    thrust.grid(True, alpha=0.3)

    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
