"""An LQR from python-control holds the depth and heading of the nonlinear MARES (maresim.linear).

The plant is linearised about steady level flight at u = 1 m/s (maresim.linear.trim and linearize);
x and y are dropped (nothing is to hold them), which leaves the 10 states z, phi, theta, psi, u, v, w,
p, q, r and the four thrusts. ``control.lqr`` gives the gain K; the thrusts are the trim's plus the
correction -K (x - x_trim), the depth and heading errors clipped so that a large step stays within the
region where the linear model holds. The law flies the NONLINEAR plant through ``maresim.Simulation``
on a leg whose two parts are ``{ mode = "external", control = "thrust" }``, reading the true state.

Run it (python docs/examples/lqr_depth_heading.py) to print the errors after settling;
tests/test_linear.py flies it and checks them against the log.
"""

from __future__ import annotations

import math

import control
import numpy as np

import maresim
from maresim.linear import STATE_NAMES, linearize, trim

#: The states the LQR feeds back (x and y are left free).
FEEDBACK = ("z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
#: Bryson's rule: the largest deviation wanted of each fed-back state, and of each thrust (N).
LARGEST = {"z": 0.2, "phi": 0.5, "theta": 0.1, "psi": math.radians(2.0), "u": 0.05, "v": 1.0, "w": 1.0,
           "p": 1.0, "q": 1.0, "r": 1.0}
LARGEST_THRUST = 10.0
#: Errors beyond these are clipped before the feedback (m, rad).
DEPTH_ERROR_CLIP, HEADING_ERROR_CLIP = 0.5, math.radians(10.0)


def design(vehicle, u: float, depth: float, heading: float):
    """The trim at (u, depth, heading) and the LQR gain K (4 x 10) on the reduced linear model."""
    level = trim(vehicle, u=u, depth=depth, heading=heading)
    plant = linearize(vehicle, level)
    keep = [STATE_NAMES.index(name) for name in FEEDBACK]
    a, b = plant.A[np.ix_(keep, keep)], plant.B[keep, :]
    q = np.diag([1.0 / LARGEST[name] ** 2 for name in FEEDBACK])
    r = np.eye(4) / LARGEST_THRUST ** 2
    gain, _, _ = control.lqr(a, b, q, r)
    return level, np.asarray(gain), keep


def mission(start_depth: float, u: float, duration: float) -> dict:
    """A mission of one leg whose four thrusts come from the caller, starting at speed u heading north."""
    external = {"mode": "external", "control": "thrust"}
    return {"name": "lqr-depth-heading", "seed": 1, "max_time": duration,
            "start": {"position": [0.0, 0.0, start_depth], "attitude_deg": [0.0, 0.0, 0.0], "velocity": [u, 0.0, 0.0]},
            "legs": [{"name": "lqr", "vertical": external, "horizontal": external}]}


def fly(depth: float = 8.0, heading_deg: float = 45.0, u: float = 1.0, start_depth: float = 5.0,
        duration: float = 300.0):
    """Fly the LQR to ``depth`` (m) and ``heading_deg`` at ``u`` (m/s); returns the FlightResult."""
    vehicle = maresim.load_vehicle("mares")
    heading = math.radians(heading_deg)
    level, gain, keep = design(vehicle, u, depth, heading)
    reference, thrust = level.state_vector, level.thrust_vector
    limit = np.array([thruster.max_force for thruster in vehicle.thrusters_in_order()])
    sim = maresim.Simulation(mission(start_depth, u, duration))
    while not sim.done:
        s = sim.state
        error = np.array([getattr(s, name) for name in STATE_NAMES]) - reference
        error[2] = np.clip(error[2], -DEPTH_ERROR_CLIP, DEPTH_ERROR_CLIP)
        error[5] = np.clip(math.remainder(error[5], 2.0 * math.pi), -HEADING_ERROR_CLIP, HEADING_ERROR_CLIP)
        sim.set_thrust(np.clip(thrust - gain @ error[keep], -limit, limit))
        sim.step()
    return sim.result()


if __name__ == "__main__":
    log = fly().log
    settled = log[log.t >= 100.0]
    print(f"after 100 s: depth error {np.abs(settled.z - 8.0).max():.2e} m, heading error "
          f"{np.degrees(np.abs(settled.psi - math.radians(45.0)).max()):.2e} deg, max |thrust| "
          f"{max(np.abs(log[f'f_{n}_cmd']).max() for n in ('port', 'starboard', 'fore', 'aft')):.2f} N")
