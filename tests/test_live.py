"""``maresim run --live``: a Foxglove WebSocket client (websockets, in a process of its own) watching a flight while
it flies.

The client speaks the protocol itself (foxglove.sdk.v1: the server's ``advertise``, the client's ``subscribe``,
binary ``messageData`` frames of opcode 1, subscription id, log time and payload) and decodes the payload with
the schema the server advertised (a protobuf FileDescriptorSet), so that what it checks is what Foxglove gets.
"""

from __future__ import annotations

import base64
import json
import math
import struct
import multiprocessing
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import maresim
from maresim.cli import app, with_live_port
from maresim.errors import InputError

pytest.importorskip("foxglove")
pytest.importorskip("websockets.sync.client")

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402

from maresim.link.live import DEFAULT_PORT, check_live, fly_live  # noqa: E402
from maresim.mission.loading import load_mission  # noqa: E402

LINE = Path(__file__).resolve().parents[1] / "src" / "maresim" / "missions" / "paper" / "line.toml"
RATE = 150.0  # the line's 697 s of mission in under 5 s of wall clock
LOG_HZ = 10  # the rows served: 7,000 (1,500 a second at RATE; unpaced, they all go in about 0.5 s)
WANTED = ("/vehicle/pose", "/mission/plan")


def message_class(channel: dict):
    """The protobuf class of an advertised channel, from its schema (a base64 FileDescriptorSet)."""
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def watch(port: int, subscribed, out) -> None:
    """The client, in a process of its own: connects, subscribes to WANTED once advertised (``subscribed`` is set
    then), and keeps every message (topic, log time ns, payload bytes, wall time received: CLOCK_MONOTONIC, the
    same in every process) until the server goes away; then puts ("done", topics, the advertised channels by
    topic, the messages) on ``out``, or ("error", text)."""
    from websockets.sync.client import connect
    from websockets.exceptions import ConnectionClosed

    topics, channels, received, by_subscription = set(), {}, [], {}
    try:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10,
                     max_size=None) as ws:
            try:
                for frame in ws:
                    if isinstance(frame, str):
                        op = json.loads(frame)
                        if op["op"] != "advertise":
                            continue
                        topics |= {channel["topic"] for channel in op["channels"]}
                        chosen = [c for c in op["channels"] if c["topic"] in WANTED]
                        for channel in chosen:
                            by_subscription[channel["id"]] = channel["topic"]
                            channels[channel["topic"]] = {key: channel[key] for key in ("schema", "schemaName")}
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in chosen]}))
                        if set(by_subscription.values()) == set(WANTED):
                            subscribed.set()
                        continue
                    opcode, subscription, log_time = struct.unpack_from("<BIQ", frame)
                    if opcode == 1:
                        received.append((by_subscription[subscription], log_time, bytes(frame[13:]),
                                         time.monotonic()))
            except ConnectionClosed:
                pass
    except Exception as exc:  # noqa: BLE001  (reported by the test)
        out.put(("error", repr(exc)))
        subscribed.set()
        return
    out.put(("done", topics, channels, received))


class Client:
    """The watching process (``watch``) and, once it is done, what it saw: ``topics``, ``received`` (topic, log
    time ns, decoded message, wall time), ``error``."""

    def __init__(self, port: int) -> None:
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: no fork of the server's threads
        self.subscribed, self._out = context.Event(), context.Queue()
        self._process = context.Process(target=watch, args=(port, self.subscribed, self._out), daemon=True)
        self._process.start()
        self.topics, self.received, self.error = set(), [], None

    def join(self, timeout: float) -> None:
        """Wait for the process's report (read before joining: a large one would block the process), decode it."""
        report = self._out.get(timeout=timeout)
        self._process.join(timeout)
        if report[0] == "error":
            self.error = report[1]
            return
        _, self.topics, channels, raw = report
        kinds = {topic: message_class(channel) for topic, channel in channels.items()}
        self.received = [(topic, ns, kinds[topic].FromString(payload), wall) for topic, ns, payload, wall in raw]


@pytest.fixture(scope="module")
def watched(tmp_path_factory):
    """The line flown live at RATE into a folder, watched by a Client: (client, the live run, the folder)."""
    folder = tmp_path_factory.mktemp("live")
    mission = folder.parent / "line_10hz.toml"
    mission.write_text(LINE.read_text() + f"\n[log]\nrate_hz = {LOG_HZ}\n")
    clients = []

    def ready(port: int) -> None:
        client = Client(port)
        clients.append(client)
        assert client.subscribed.wait(60), "the client did not subscribe"

    flown = fly_live(load_mission(mission), folder, port=0, rate=RATE, plots=False, on_ready=ready)
    clients[0].join(60)
    assert clients[0].error is None, clients[0].error
    return clients[0], flown, folder


def test_the_poses_served_are_the_true_state_at_their_time(watched):
    """Each /vehicle/pose message is the true state of the run's log at its stamp, in ENU (x east = y,
    y north = x, z up = -z; yaw = pi/2 - psi), stamped in the frame's header and the message alike.

    Planted bugs it catches: the stamps one row late (``whole[first + k + 1:...]`` in _Publisher.publish: every
    pose 1 cm off its row); x and y swapped in the pose."""
    client, _, folder = watched
    log = maresim.open_run(folder).log.set_index(np.rint(maresim.open_run(folder).log["t"] * 1e9).astype(np.int64))
    poses = [(ns, message) for topic, ns, message, _ in client.received if topic == "/vehicle/pose"]
    assert len(poses) > 0.9 * 697 * LOG_HZ, len(poses)
    stamps = np.array([m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos for _, m in poses])
    assert np.array_equal(stamps, [ns for ns, _ in poses])
    assert np.all(np.diff(stamps) > 0), "poses out of order"
    rows = log.loc[stamps]  # KeyError: a stamp that is no row of the log
    position = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in poses])
    np.testing.assert_allclose(position, np.c_[rows["y"], rows["x"], -rows["z"]], rtol=0, atol=1e-9)
    q = np.array([[m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z]
                  for _, m in poses])
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    wrapped = np.angle(np.exp(1j * (yaw - (math.pi / 2 - rows["psi"].to_numpy()))))
    assert np.max(np.abs(wrapped)) < 1e-9
    # the whole flight was shown, to its end
    assert stamps[-1] == np.rint(log["t"].iloc[-1] * 1e9)


def test_the_flight_is_paced_to_the_rate(watched):
    """The poses arrive over the wall time their mission time takes at RATE (measured: 1.0 of it; margin: at
    least half), not in a burst (unpaced: about a tenth).

    Planted bug it catches: ``due`` without ``/ self.rate``'s pacing (every row due at once)."""
    client = watched[0]
    arrivals = [(ns, wall) for topic, ns, _, wall in client.received if topic == "/vehicle/pose"]
    mission_span = (arrivals[-1][0] - arrivals[0][0]) / 1e9
    assert arrivals[-1][1] - arrivals[0][1] >= 0.5 * mission_span / RATE


def test_the_plan_and_the_run_folder(watched):
    """Every leg of the mission file (its name, in order) is drawn on /mission/plan, and the run's folder is
    written whole, as maresim run writes it, with every row of the log served.

    Planted bugs it catches: the plan left out of the live channels (write_plan not called); the folder's log
    not written (take without log_writer.append)."""
    client, flown, folder = watched
    legs = tomllib.loads(LINE.read_text())["legs"]
    plans = [message for topic, _, message, _ in client.received if topic == "/mission/plan"]
    assert plans, "no plan received"
    assert [e.id for e in plans[0].entities] == [f"leg-{i}" for i in range(len(legs))]
    assert [dict((kv.key, kv.value) for kv in e.metadata)["name"] for e in plans[0].entities] == \
        [leg["name"] for leg in legs]
    assert {"/tf", "/vehicle/body", "/vehicle/state"} <= client.topics
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] and summary["status"] == "completed"
    assert flown.rows == len(maresim.open_run(folder).log) > 0


@pytest.mark.parametrize(("args", "said"), [
    (["--live", "abc"], "--live 'abc': not a port; allowed: an integer in [0, 65535]"),
    (["--live", "70000", "--rate", "1e6"], "--live 70000: not a port"),
    (["--live", "--rate", "0"], "--rate 0.0: allowed: a finite number > 0"),
    (["--rate", "5"], "--rate 5: belongs to --live"),
])
def test_bad_live_arguments_are_refused_before_flying(tmp_path, args, said):
    """Planted bug it catches: check_live's range test removed (port 70000: the CLI flies, then fails to bind;
    at --rate 1e6, so that the planted bug fails the test instead of flying the line for 697 s)."""
    out = tmp_path / "out"
    result = CliRunner().invoke(app, with_live_port(["run", str(LINE), "--no-plots", "--out", str(out), *args]))
    assert result.exit_code == 2, result.output
    assert said in " ".join(result.output.split())
    assert not out.exists()


def test_live_without_a_port_takes_the_default():
    assert with_live_port(["run", "m", "--live"]) == ["run", "m", "--live", str(DEFAULT_PORT)]
    assert with_live_port(["run", "m", "--live", "--rate", "2"])[3] == str(DEFAULT_PORT)
    assert with_live_port(["run", "m", "--live", "0"]) == ["run", "m", "--live", "0"]


def test_the_library_names_each_bad_value():
    with pytest.raises(InputError) as caught:
        check_live(-1, float("nan"))
    assert [p.split(":")[0] for p in caught.value.problems] == ["--live -1", "--rate nan"]
    with pytest.raises(InputError):
        check_live(True, 1.0)
