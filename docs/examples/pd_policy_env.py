"""A hand-written PD policy flying MARES onto a line through the gymnasium env (no training).

The mission holds 5 m depth by its own controller and leaves the horizontal part to the agent; the vehicle
navigates on the paper's acoustic fixes (0.5 Hz, 1.5 m), so the policy sees the Kalman estimate, not the truth.
The policy is r_ref = -K_psi * heading_error - K_e * clip(cross_track, +-E_MAX) at a constant surge speed.

    PYTHONPATH=src python docs/examples/pd_policy_env.py
"""

from __future__ import annotations

import gymnasium
import numpy as np

import maresim.envs  # noqa: F401 (registers maresim/Mares-v0)

LINE = [[0.0, 20.0], [400.0, 20.0]]  # x, y (m): a line 20 m east of the start, heading north
MISSION = {
    "name": "pd-onto-a-line", "seed": 0, "max_time": 300.0,
    "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
    "positioning": {"rate_hz": 0.5, "sigma": 1.5},
    "legs": [{"name": "agent", "vertical": {"mode": "depth", "depth": 5.0}, "horizontal": {"mode": "external"}}],
}
SPEED, K_PSI, K_E, E_MAX = 1.0, 1.0, 0.2, 4.0  # m/s, 1/s, 1/(m s), m (the approach angle is K_E E_MAX / K_PSI)
CROSS_TRACK, HEADING_ERROR = (maresim.envs.OBSERVATION_INDEX[name] for name in ("cross_track", "heading_error"))


def pd_policy(observation: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(u, r, w, q): constant surge, the PD yaw rate, w and q unused (the mission's depth leg holds the depth)."""
    cross_track, heading_error = observation[CROSS_TRACK], observation[HEADING_ERROR]
    r = -K_PSI * heading_error - K_E * np.clip(cross_track, -E_MAX, E_MAX)
    return np.clip(np.array([SPEED, r, 0.0, 0.0]), -high, high)


def fly(line=LINE, seed: int = 1, mission=MISSION) -> list[dict]:
    """One episode; per env step the info's time and TRUE state (what the policy never sees)."""
    env = gymnasium.make("maresim/Mares-v0", mission=mission, action="references", line=line)
    observation, info = env.reset(seed=seed)
    trace = []
    while True:
        observation, reward, terminated, truncated, info = env.step(pd_policy(observation, env.action_space.high))
        trace.append({"t": info["t"], **info["true_state"]})
        if terminated or truncated:
            env.close()
            return trace


if __name__ == "__main__":
    trace = fly()
    late = [row for row in trace if row["t"] > 100.0]
    offset = np.array([row["y"] - LINE[0][1] for row in late])  # the line runs north: its distance is y - 20
    print(f"{len(trace)} steps to t = {trace[-1]['t']:.0f} s; after 100 s the TRUE distance from the line is "
          f"{np.sqrt(np.mean(offset ** 2)):.2f} m RMS, {np.max(np.abs(offset)):.2f} m at most")
