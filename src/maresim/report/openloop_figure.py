"""The figure of an open-loop run: path, depth, attitude, velocities and thrusts against time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.vehicle import THRUSTER_NAMES  # noqa: E402
from ..sim.log import TickLog  # noqa: E402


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

    attitude = axes[0, 2]
    for name, label in (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw")):
        values = np.degrees(np.unwrap(log[name])) if name == "psi" else np.degrees(log[name])
        attitude.plot(t, values, label=label)
    attitude.set_xlabel("t (s)")
    attitude.set_ylabel("angle (deg)")
    attitude.set_title("attitude (yaw unwrapped)")
    attitude.legend(loc="best")
    attitude.grid(True, alpha=0.3)

    speeds = axes[1, 0]
    for name in ("u", "v", "w"):
        speeds.plot(t, log[name], label=name)
    speeds.set_xlabel("t (s)")
    speeds.set_ylabel("velocity relative to water (m/s)")
    speeds.set_title("linear velocities")
    speeds.legend(loc="best")
    speeds.grid(True, alpha=0.3)

    rates = axes[1, 1]
    for name in ("p", "q", "r"):
        rates.plot(t, np.degrees(log[name]), label=name)
    rates.set_xlabel("t (s)")
    rates.set_ylabel("angular rate (deg/s)")
    rates.set_title("angular rates")
    rates.legend(loc="best")
    rates.grid(True, alpha=0.3)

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
