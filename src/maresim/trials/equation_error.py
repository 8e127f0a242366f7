"""The first estimate of ``maresim identify``: equation-error least squares on the rows of eq. (4).

Each row of eq. (4), (M_RB + M_A) nu_dot + C(nu) nu + D(nu) nu + g(eta) - P f = 0, is affine in every
parameter identify may free (damping, lift, added mass, net buoyancy, z_g, the thrust gains:
:mod:`.parameters`). With nu, nu_dot, the attitude, the depth and the delivered thrust taken from the trials,
the rows of the subsystems the free parameters belong to (surge, sway, heave, roll, pitch, yaw: each
parameter's ``rows``) are one linear least-squares problem, solved within the parameters' sign bounds
(scipy's ``lsq_linear``), each row weighted by the spread of its own equation error (estimated once at the
vehicle's values, then once more at the solution).

The measured channels are smoothed and differentiated on each channel's own samples
(:func:`.equation_terms.local_fit`, a Savitzky-Golay filter of the first order for samples at any times): at each time of a 10 Hz grid, from the
channel's samples within ``SMOOTHING_HALF_WIDTH`` seconds, the value is their mean weighted by a parabola
and the derivative the slope of the straight line fitted to them, which is the derivative averaged by the
same parabola. The thrust (the commands saturated at each
thruster's ``max_force`` and lagged by its ``time_constant``, or the delivered thrust of a log that has only
that) goes through the same filter, so that both sides of the equation are smoothed alike. A grid time is used
only where every channel has at least ``MINIMUM_SAMPLES`` samples within the half-width on both sides.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..model.packed import pack_vehicle
from ..model.vehicle import THRUSTER_NAMES, Vehicle, mass_matrix, thrust_allocation_matrix
from .equation_terms import force_terms, local_fit
from .parameters import FreeParameter, thrust_efficiency, with_values
from .trial import Trial

#: The grid of the equation error (s) and the half-width of the local fit (s).
GRID_PERIOD = 0.1
SMOOTHING_HALF_WIDTH = 1.0
#: Samples a channel needs within the half-width, on each side of a grid time, for the time to be used.
MINIMUM_SAMPLES = 2
VELOCITY_CHANNELS = ("u", "v", "w", "p", "q", "r")
ATTITUDE_CHANNELS = ("z", "phi", "theta")
COMMAND_COLUMNS = tuple(f"f_{name}_cmd" for name in THRUSTER_NAMES)
DELIVERED_COLUMNS = tuple(f"f_{name}" for name in THRUSTER_NAMES)


class Smoothed:
    """The channels of the trials on the grid where all of them are defined: ``nu``, ``nu_dot`` (n x 6),
    ``depth``, ``phi``, ``theta`` (n), ``thrust`` (n x 4, the thrust each thruster delivers at gain 1) and the
    ``trial`` index of each grid time."""

    def __init__(self, trials: Sequence[Trial], vehicle: Vehicle) -> None:
        parts: dict[str, list[np.ndarray]] = {name: [] for name in ("nu", "nu_dot", "eta", "thrust", "trial")}
        for index, trial in enumerate(trials):
            t = trial.data["t"].to_numpy(dtype=float)
            grid = np.arange(t[0] + SMOOTHING_HALF_WIDTH, t[-1] - SMOOTHING_HALF_WIDTH + 1e-9, GRID_PERIOD)
            keep = np.ones(len(grid), bool)
            nu, nu_dot = np.zeros((len(grid), 6)), np.zeros((len(grid), 6))
            for axis, name in enumerate(VELOCITY_CHANNELS):
                if name in trial.channels and trial.data[name].notna().any():
                    fitted = _fitted(trial, name, grid)
                    nu[:, axis], nu_dot[:, axis] = fitted[:, 0], fitted[:, 1]
                    keep &= _usable(fitted)
            eta = np.zeros((len(grid), 3))
            for axis, name in enumerate(ATTITUDE_CHANNELS):
                if name in trial.channels and trial.data[name].notna().any():
                    fitted = _fitted(trial, name, grid)
                    eta[:, axis] = fitted[:, 0]
                    keep &= _usable(fitted)
            thrust = np.zeros((len(grid), 4))
            for k, (times, values) in enumerate(delivered_thrust(trial, vehicle)):
                fitted = np.empty((len(grid), 4))
                local_fit(times, values, grid, SMOOTHING_HALF_WIDTH, fitted)
                thrust[:, k] = fitted[:, 0]
                keep &= _usable(fitted)
            for name, value in (("nu", nu), ("nu_dot", nu_dot), ("eta", eta), ("thrust", thrust)):
                parts[name].append(value[keep])
            parts["trial"].append(np.full(int(keep.sum()), index))
        self.nu = np.ascontiguousarray(np.concatenate(parts["nu"]))
        self.nu_dot = np.concatenate(parts["nu_dot"])
        eta = np.concatenate(parts["eta"])
        self.depth, self.phi, self.theta = (np.ascontiguousarray(eta[:, k]) for k in range(3))
        self.thrust = np.concatenate(parts["thrust"])
        self.trial = np.concatenate(parts["trial"])

    def __len__(self) -> int:
        return len(self.trial)

    def row_errors(self, vehicle: Vehicle, values: Mapping[str, float]) -> np.ndarray:
        """The equation error of eq. (4) at each grid time (n x 6) for ``vehicle`` with ``values`` set."""
        chosen = with_values(vehicle, values, source="equation error")
        terms = np.empty((len(self), 6))
        force_terms(self.nu, self.depth, self.phi, self.theta, pack_vehicle(chosen), terms)
        allocation = thrust_allocation_matrix(chosen.thrusters_in_order())
        delivered = self.thrust * thrust_efficiency(values)
        return self.nu_dot @ mass_matrix(chosen).T + terms - delivered @ allocation.T


def _fitted(trial: Trial, channel: str, grid: np.ndarray) -> np.ndarray:
    frame = trial.samples(channel)
    values = frame[channel].to_numpy(dtype=float)
    if channel == "psi":
        values = np.unwrap(values)
    out = np.empty((len(grid), 4))
    local_fit(frame["t"].to_numpy(dtype=float), values, grid, SMOOTHING_HALF_WIDTH, out)
    return out


def _usable(fitted: np.ndarray) -> np.ndarray:
    return np.isfinite(fitted[:, 0]) & (fitted[:, 2] >= MINIMUM_SAMPLES) & (fitted[:, 3] >= MINIMUM_SAMPLES)


def delivered_thrust(trial: Trial, vehicle: Vehicle) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each thruster's delivered thrust at gain 1 and its sample times: the commands ``f_*_cmd`` (where all four
    were logged) brought within the thrust limits as maresim's thrusters block does (each pair's differential
    kept: :func:`maresim.control.allocation.allocate_pair`), then lagged by each thruster's ``time_constant``
    (held between samples); or the delivered ``f_*`` where the trial has no commands."""
    commanded = all(name in trial.channels and trial.data[name].notna().any() for name in COMMAND_COLUMNS)
    if not commanded:
        return [(frame["t"].to_numpy(dtype=float), frame[name].to_numpy(dtype=float))
                for name in DELIVERED_COLUMNS for frame in [trial.samples(name)]]
    thrusters = vehicle.thrusters_in_order()
    frame = trial.data[["t", *COMMAND_COLUMNS]].dropna()
    times, commands = frame["t"].to_numpy(dtype=float), frame[list(COMMAND_COLUMNS)].to_numpy(dtype=float)
    applied = np.empty_like(commands)
    for first in (0, 2):  # each pair within its limit, its differential kept (maresim's allocation)
        limit = thrusters[first].max_force
        common = 0.5 * (commands[:, first] + commands[:, first + 1])
        differential = np.clip(0.5 * (commands[:, first] - commands[:, first + 1]), -limit, limit)
        room = limit - np.abs(differential)
        common = np.clip(common, -room, room)
        applied[:, first], applied[:, first + 1] = common + differential, common - differential
    result = []
    for k, thruster in enumerate(thrusters):
        values = np.clip(applied[:, k], -thruster.max_force, thruster.max_force)
        if thruster.time_constant > 0.0:
            values = _lagged(times, values, thruster.time_constant)
        result.append((times, values))
    return result


def _lagged(times: np.ndarray, held: np.ndarray, time_constant: float) -> np.ndarray:
    """tau f_dot = command - f, the command held between samples, from f = the first command."""
    out = np.empty_like(held)
    out[0] = held[0]
    decay = np.exp(-np.diff(times) / time_constant)
    for k in range(1, len(held)):
        out[k] = held[k - 1] + (out[k - 1] - held[k - 1]) * decay[k - 1]
    return out


def first_estimate(smoothed: Smoothed, vehicle: Vehicle, parameters: Sequence[FreeParameter],
                   initial: np.ndarray, bounds: tuple[np.ndarray, np.ndarray], scale: np.ndarray) -> np.ndarray:
    """The equation-error estimate of ``parameters`` (from ``initial``, the vehicle's values), within ``bounds``.

    The rows fitted are those of the parameters' subsystems; a parameter the rows do not excite stays at its
    initial value (a weak pull to it, 1e-6 of the mean information of a parameter, keeps the problem regular)."""
    from scipy.optimize import lsq_linear

    names = [entry.name for entry in parameters]
    rows = sorted({row for entry in parameters for row in entry.rows})
    base = dict(zip(names, initial))
    error0 = smoothed.row_errors(vehicle, base)[:, rows]
    columns = []
    for k, name in enumerate(names):
        step = dict(base)
        step[name] = initial[k] + scale[k]
        columns.append(((smoothed.row_errors(vehicle, step)[:, rows] - error0) / scale[k]).ravel(order="F"))
    design = np.column_stack(columns) * scale  # in units of each parameter's scale
    target = -error0.ravel(order="F")
    lower, upper = (bounds[0] - initial) / scale, (bounds[1] - initial) / scale
    n = len(smoothed)
    estimate = np.zeros(len(names))
    for _ in range(2):  # weights from the spread of each row's error: at the initial values, then at the estimate
        residual = (target - design @ estimate).reshape(len(rows), n)
        spread = np.maximum(np.sqrt(np.mean(residual ** 2, axis=1)), 1e-12)
        weights = np.repeat(1.0 / spread, n)
        weighted = design * weights[:, None]
        pull = np.sqrt(1e-6 * max(float(np.mean(np.sum(weighted ** 2, axis=0))), 1e-300))
        stacked = np.vstack([weighted, pull * np.eye(len(names))])
        rhs = np.concatenate([target * weights, np.zeros(len(names))])
        estimate = lsq_linear(stacked, rhs, bounds=(lower, upper), method="trf", lsmr_tol="auto").x
    return initial + estimate * scale
