"""The software-in-the-loop figures of docs/sil.md (printed, never asserted; not a test):

(a) real-time tick lateness over IMC: plant mode on the realtime clock, a client in another process answering each
    SimulatedState at once with four SetThrusterActuation; the link's lateness column, p50/p90/p99/max in ms;
(b) a depth step (2 m -> 5 m) flown by a client's own depth controller (a PID on depth to the fore and aft
    thrusts, a PD on pitch between them; the client is the vehicle's software) three ways: in process (a lock-stepped
    Link), lock-stepped over IMC (the client in another process, IMC's fp32 states), and over IMC in real time
    with a 100 ms command latency (the paper's loss of synchronism): overshoot and settling time of the true depth.

    python benchmarks/sil_figures.py [SECONDS]        (the real-time run's length; default 5)
    python benchmarks/sil_figures.py client PORT TICKS (the client; run by the figures)
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time

ORIGIN = (41.1855, -8.7034)
START_DEPTH, TARGET_DEPTH = 2.0, 5.0
KP, KI, KD, K_THETA, K_Q = 0.8, 0.02, 2.0, 1.5, 0.8  # fractions of max_force per m, m s, m/s; per rad, rad/s


class DepthPid:
    """The client's depth controller: fore = aft = PID(z_ref - z) - KD w (positive thrust pushes down), and a PD on
    pitch split between them (fore - aft), each a fraction of max_force in [-1, 1]."""

    def __init__(self, dt: float) -> None:
        self.dt, self.integral = dt, 0.0

    def __call__(self, z: float, w: float, theta: float, q: float) -> list[float]:
        error = TARGET_DEPTH - z
        self.integral = max(-5.0, min(5.0, self.integral + error * self.dt))
        heave = KP * error + KI * self.integral - KD * w
        pitch = -K_THETA * theta - K_Q * q
        clip = lambda value: max(-1.0, min(1.0, value))  # noqa: E731
        return [0.0, 0.0, clip(heave + pitch), clip(heave - pitch)]


def client_main(port: int, ticks: int) -> dict:
    """Answer each SimulatedState at once with the controller's four actuations, for ``ticks`` states."""
    import imcpy

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10.0)
    server = ("127.0.0.1", port)
    hello = imcpy.Heartbeat()
    hello.src, hello.dst = 0x4001, 0xFFFF
    sock.sendto(imcpy.Packet.serialize(hello), server)
    controller = DepthPid(0.01)
    actuations = [imcpy.SetThrusterActuation() for _ in range(4)]
    states = 0
    while states < ticks:
        try:
            message = imcpy.Packet.deserialize(sock.recv(65535))
        except socket.timeout:  # the run has ended (a paced plant started before this client came)
            break
        sock.settimeout(2.0)
        if message.msg_name != "SimulatedState":
            continue
        states += 1
        for thruster, (actuation, value) in enumerate(zip(actuations, controller(message.z, message.w, message.theta,
                                                                                 message.q))):
            actuation.id, actuation.value, actuation.src, actuation.dst = thruster, value, 0x4001, 0xFFFF
            sock.sendto(imcpy.Packet.serialize(actuation), server)
    return {"states": states}


def mission(max_time: float):
    from maresim.mission.loading import mission_from_dict

    return mission_from_dict({
        "name": "silstep", "seed": 1, "max_time": max_time, "origin": {"latitude": ORIGIN[0], "longitude": ORIGIN[1]},
        "start": {"position": [0.0, 0.0, START_DEPTH], "attitude_deg": [0.0, 0.0, 0.0]},
        "legs": [{"name": "client", "vertical": {"mode": "external", "control": "thrust"},
                  "horizontal": {"mode": "external", "control": "thrust"}}]}, source="silstep", base_dir=None)


def served(loaded, ticks: int, **options):
    """The plant served over IMC in a thread, this file's client in another process; the server."""
    from maresim.link.imc_serve import ImcServer

    server = ImcServer(loaded, port=0, wait=60.0, idle=5.0, **options)
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, os.path.abspath(__file__), "client", str(server.address[1]), str(ticks)],
                   check=True, capture_output=True, timeout=600, env=environment)
    server.stop()
    thread.join(10.0)
    server.endpoint.close()
    return server


def in_process(loaded, latency: float = 0.0):
    """The same controller on a lock-stepped Link in this process (float64 states), its commands ``latency`` late."""
    from maresim.flight.simulation import Simulation
    from maresim.link import Link

    link = Link(Simulation(loaded), clock="lockstep", latency=latency)
    controller, limits = DepthPid(link.simulation.control_period), link.bounds.thrust
    while not link.done:
        s = link.state
        link.command(thrust=[f * m for f, m in zip(controller(s.z, s.w, s.theta, s.q), limits)])
        link.advance()
    return link


def step_figures(t, z, t0: float = 0.0) -> tuple[float, float]:
    """(overshoot, m beyond the target; settling time, s from ``t0`` to stay within 5 % of the step) of the depth
    ``z`` from ``t0`` (the first command's tick: a paced plant flies from the serve's start, before its client)."""
    import numpy as np

    t, z = np.asarray(t), np.asarray(z)
    t, z = t[t >= t0 - 1e-9] - t0, z[t >= t0 - 1e-9]
    overshoot = max(0.0, float(np.max(z) - TARGET_DEPTH))
    band = 0.05 * abs(TARGET_DEPTH - START_DEPTH)
    outside = np.nonzero(np.abs(z - TARGET_DEPTH) > band)[0]
    settling = float(t[outside[-1] + 1] - t[0]) if len(outside) and outside[-1] + 1 < len(t) else (
        math.nan if len(outside) else 0.0)
    return overshoot, settling


def main(seconds: float) -> None:
    import numpy as np

    ticks = int(round(seconds / 0.01))
    realtime = served(mission(seconds + 1.0), ticks, clock="realtime")
    lateness = realtime.link.log["lateness"] * 1e3
    lateness = lateness[np.isfinite(lateness)]
    p50, p90, p99 = np.percentile(lateness, [50, 90, 99])
    print(f"(a) real-time tick lateness over IMC, {len(lateness)} ticks, a client answering at once: "
          f"p50 {p50:.3f} ms, p90 {p90:.3f} ms, p99 {p99:.3f} ms, max {lateness.max():.3f} ms (load average "
          f"{os.getloadavg()[0]:.1f})")

    step_time = 30.0
    step_ticks = int(round(step_time / 0.01))
    flights = {"in process (lockstep)": in_process(mission(step_time)),
               "over IMC, lockstep": served(mission(step_time), step_ticks + 1).link,
               "in process (lockstep), 100 ms latency": in_process(mission(step_time), latency=0.1),
               "over IMC, realtime, 100 ms latency": served(mission(step_time + 10.0), 10**9, clock="realtime",
                                                             latency=0.1).link}
    print(f"(b) a depth step {START_DEPTH:g} m -> {TARGET_DEPTH:g} m flown by the client's PID, true depth over "
          f"{step_time:g} s from the client's first command:")
    base = None
    for name, link in flights.items():
        log = link.result().log
        applied = link.log["applied"]
        t0 = float(link.log["t"][np.argmax(applied > 0)])  # the first tick with a command
        t = np.asarray(log["t"])
        keep = (t >= t0 - 1e-9) & (t <= t0 + step_time + 1e-9)
        overshoot, settling = step_figures(t[keep], np.asarray(log["z"])[keep], t0)
        z = np.asarray(log["z"])[keep]
        if base is None:
            base = (overshoot, settling, z)
        n = min(len(z), len(base[2]))
        share = 100 * overshoot / (TARGET_DEPTH - START_DEPTH)
        print(f"    {name:38s} overshoot {1e3 * overshoot:.1f} mm ({share:.2f} "
              f"%), settling (5 %) {settling:.2f} s; vs in process: overshoot {1e3 * (overshoot - base[0]):+.1f} mm, "
              f"settling {settling - base[1]:+.2f} s, largest depth difference "
              f"{1e3 * np.max(np.abs(z[:n] - base[2][:n])):.1f} mm")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "client":
        print(json.dumps(client_main(int(sys.argv[2]), int(sys.argv[3]))))
    else:
        main(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0)
