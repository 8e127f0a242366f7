"""A Kalman filter of [x, y, cx, cy] written for the tests (numpy), to check the loop's estimator against: it takes
position fixes at their time of validity once they have arrived (rewinding to the estimate then and replaying the
predictions since), each with its own covariance, between them predicting with the velocity through the water the
loop's process model gave (the log's v_est - current_est)."""

from __future__ import annotations

import math

import numpy as np


def kalman_replay(log, tuning, period: float, valid, arrival, measured, noise):
    """The estimate the filter shows at every tick of ``log`` (rows x 2), and each fix's status ("accepted" or
    "rejected" by the gate on its normalised innovation), for fixes k valid at tick ``valid[k]``, arriving at tick
    ``arrival[k]`` (in arrival order), of positions ``measured[k]`` with covariance ``noise[k]`` = (var x, cov xy,
    var y); ``tuning`` the mission's [estimator] (noise densities, initial sigmas, gate). Starts where the log's
    estimate does, with no current. No reset: a run that resets is not for this oracle."""
    water = np.column_stack([log["vx_est"] - log["current_x_est"], log["vy_est"] - log["current_y_est"]])
    F = np.eye(4)
    F[0, 2] = F[1, 3] = period
    Q = np.diag([tuning.position_noise ** 2] * 2 + [tuning.current_noise ** 2] * 2) * period
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    x = np.array([log["x_est"][0], log["y_est"][0], 0.0, 0.0])
    P = np.diag([tuning.initial_sigma ** 2] * 2 + [tuning.initial_current_sigma ** 2] * 2)
    before = {}  # tick: the estimate before it
    estimates, statuses, due = np.empty((len(log), 2)), [], 0

    def predict(x, P, k):
        return F @ x + period * np.array([*water[k], 0.0, 0.0]), F @ P @ F.T + Q

    for k in range(len(log)):
        before[k] = (x, P)
        while due < len(arrival) and arrival[due] == k:
            x, P = before[valid[due]]
            R = np.array([[noise[due][0], noise[due][1]], [noise[due][1], noise[due][2]]])
            nu = measured[due] - H @ x
            S = H @ P @ H.T + R
            if math.sqrt(nu @ np.linalg.solve(S, nu)) > tuning.gate:
                statuses.append("rejected")
            else:
                K = P @ H.T @ np.linalg.inv(S)
                x, A = x + K @ nu, np.eye(4) - K @ H
                P = A @ P @ A.T + K @ R @ K.T
                statuses.append("accepted")
            for past in range(valid[due], k):
                before[past] = (x, P)
                x, P = predict(x, P, past)
            before[k] = (x, P)
            due += 1
        estimates[k] = x[:2]
        x, P = predict(x, P, k)
    return estimates, statuses
