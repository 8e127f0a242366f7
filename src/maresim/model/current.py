"""Ocean current in the earth frame: constant, or slowly varying (first-order Gauss-Markov).

The current is irrotational and enters the kinematics through the relative velocity (docs/conventions.md):
eta_dot(1:3) = J v_r(1:3) + v_f. A profile is a table of (time, velocity) samples that the kernels
interpolate linearly; a constant current is a one-row table. A varying current's acceleration is
neglected in the dynamics, as the paper neglects fluid acceleration (for a neutrally buoyant body
the Froude-Krylov and added-mass reactions to it cancel the body's own inertia).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from ..compiled import inline_kernel


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class CurrentProfile:
    """Current velocity samples: ``times`` (n,) ascending, ``velocities`` (n, 3) in m/s, NED."""

    times: np.ndarray
    velocities: np.ndarray

    @classmethod
    def constant(cls, velocity=(0.0, 0.0, 0.0)) -> "CurrentProfile":
        return cls(times=np.zeros(1), velocities=np.asarray(velocity, dtype=float).reshape(1, 3))

    @classmethod
    def gauss_markov(
        cls,
        *,
        mean_velocity,
        speed_sigma: float,
        direction_sigma_deg: float,
        time_constant: float,
        duration: float,
        rng: np.random.Generator,
        sample_period: float = 1.0,
    ) -> "CurrentProfile":
        """Horizontal speed and direction each a first-order Gauss-Markov process about the mean.

        ``speed_sigma`` and ``direction_sigma_deg`` are the stationary standard deviations; the
        process starts at the mean. A negative speed sample reverses the direction (speed is |s|).
        The vertical component stays at its mean.
        """
        mean = np.asarray(mean_velocity, dtype=float)
        mean_speed = float(np.hypot(mean[0], mean[1]))
        mean_direction = float(np.arctan2(mean[1], mean[0]))
        count = int(np.ceil(duration / sample_period)) + 2
        times = np.arange(count) * sample_period
        decay = np.exp(-sample_period / time_constant)
        spread = np.sqrt(1.0 - decay * decay)
        noise = rng.standard_normal((count, 2))
        speed_dev = np.zeros(count)
        direction_dev = np.zeros(count)
        direction_sigma = np.radians(direction_sigma_deg)
        for k in range(1, count):
            speed_dev[k] = decay * speed_dev[k - 1] + speed_sigma * spread * noise[k, 0]
            direction_dev[k] = decay * direction_dev[k - 1] + direction_sigma * spread * noise[k, 1]
        speed = mean_speed + speed_dev
        direction = mean_direction + direction_dev
        velocities = np.column_stack([speed * np.cos(direction), speed * np.sin(direction), np.full(count, mean[2])])
        return cls(times=times, velocities=velocities)


@inline_kernel
def current_at(t: float, times: np.ndarray, velocities: np.ndarray, out: np.ndarray) -> None:
    """out = the current at time t, linear between samples and held beyond the ends."""
    count = times.shape[0]
    if count == 1 or t <= times[0]:
        index, weight = 0, 0.0
    elif t >= times[count - 1]:
        index, weight = count - 2, 1.0
    else:
        index = np.searchsorted(times, t, side="right") - 1
        weight = (t - times[index]) / (times[index + 1] - times[index])
    for axis in range(3):
        if count == 1:
            out[axis] = velocities[0, axis]
        else:
            out[axis] = (1.0 - weight) * velocities[index, axis] + weight * velocities[index + 1, axis]
