"""``maresim serve --live``: a served flight (vehicle mode, lock-stepped by test_imc_vehicle's console in a process of
its own) shown in Foxglove as it flies, watched by test_live's websockets client (another process)."""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets.sync.client")
imcpy = pytest.importorskip("imcpy")

import maresim  # noqa: E402
from test_imc_plant import run_client  # noqa: E402
from test_imc_vehicle import vehicle_mission  # noqa: E402
from test_live import Client  # noqa: E402


def test_a_served_plan_is_shown_live_with_its_legs(tmp_path):
    """The console flies test_imc_vehicle's plan (a Goto, a StationKeeping) over IMC; the live client receives a
    /vehicle/pose for rows of the run's log, each the true state at its stamp in ENU (x east = y, y north = x, z up
    = -z), to the end, and the plan redrawn with the legs the console's plan wrote ("survey go", ...).

    Planted bugs it caught: the live view's plan not redrawn when the legs change (only "hold 0" drawn); the last
    feed after the serve left out (the poses end before the log's last row)."""
    from maresim.link.imc_serve import serve_imc

    loaded = vehicle_mission(max_time=200.0, log={"rate_hz": 10.0})
    address, clients, outcome = threading.Event(), [], {}

    def on_live(port: int) -> None:
        client = Client(port)
        clients.append(client)
        client.subscribed.wait(60)

    def on_ready(where) -> None:
        outcome["address"] = where
        address.set()

    def serve() -> None:
        outcome["served"] = serve_imc(loaded, tmp_path / "run", mode="vehicle", on_ready=on_ready, plots=False,
                                      live_port=0, on_live=on_live, port=0, wait=60.0, idle=4.0)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    assert address.wait(60)
    # two Heartbeats (a greeting, a lockstep trigger: the first rows, which open the live view) from this process,
    # so that the live client is subscribed before the console comes
    priming = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    priming.bind(("127.0.0.1", 0))
    for _ in range(2):
        priming.sendto(imcpy.Packet.serialize(imcpy.Heartbeat()), tuple(outcome["address"]))
        time.sleep(0.2)
    deadline = time.monotonic() + 120
    while not (clients and clients[0].subscribed.is_set()) and time.monotonic() < deadline:
        time.sleep(0.1)
    priming.close()
    console = run_client(outcome["address"][1], "plan", 3000, script=__file__.replace("test_serve_live",
                                                                                         "test_imc_vehicle"))
    assert console["states"][-1]["outcome"] == 1  # SUCCESS
    thread.join(60)
    assert not thread.is_alive()
    client = clients[0]
    client.join(60)
    assert client.error is None, client.error
    log = maresim.open_run(tmp_path / "run").log
    log = log.set_index(np.rint(log["t"] * 1e9).astype(np.int64))
    poses = [(ns, message) for topic, ns, message, _ in client.received if topic == "/vehicle/pose"]
    stamps = np.array([ns for ns, _ in poses])
    assert len(poses) > 0.9 * len(log) and np.all(np.diff(stamps) > 0)
    rows = log.loc[stamps]
    position = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in poses])
    np.testing.assert_allclose(position, np.c_[rows["y"], rows["x"], -rows["z"]], rtol=0, atol=1e-9)
    assert stamps[-1] == log.index[-1]
    plans = [message for topic, _, message, _ in client.received if topic == "/mission/plan"]
    names = {dict((kv.key, kv.value) for kv in e.metadata)["name"] for e in plans[-1].entities}
    assert {"survey go", "survey keep approach", "survey keep hold"} <= names, names
    assert not math.isnan(rows["x"].iloc[-1])
