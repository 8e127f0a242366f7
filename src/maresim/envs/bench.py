"""How fast the env steps from a Python loop (the figure of docs/envs.md)."""

from __future__ import annotations

import time
from typing import Any

import gymnasium
import numpy as np

from . import ENV_ID


def env_steps_per_second(action: str = "references", *, steps: int = 20_000, frame_skip: int = 1,
                         **env_options: Any) -> float:
    """Env steps per second of wall time of a loop of ``env.step`` (made with gymnasium.make, so with its
    wrappers) holding a fixed action, resetting at the end of each episode; the first reset, which may compile
    the simulation, is not timed. ``env_options`` go to the env (mission, line, reward, ...)."""
    env = gymnasium.make(ENV_ID, action=action, frame_skip=frame_skip, **env_options)
    try:
        env.reset(seed=0)
        high = env.action_space.high
        fixed = np.array([0.5, 0.02, 0.0, 0.0]) * high if action == "references" else 0.3 * high
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(fixed)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)
    finally:
        env.close()


__all__ = ["env_steps_per_second"]
