"""IMC over UDP, plant mode (maresim.link.imc_serve): a DUNE-like client in a separate process, built on imcpy, on
127.0.0.1 with a port the OS chose. The handshake (Announce, Heartbeat, the first SimulatedState), lock-stepped
round trips whose SimulatedStates are the in-process Simulation's states to float32 (IMC's fp32 fields) and whose
run log is the in-process log bit for bit, and bad input (garbage, a wrong sync, a bad CRC, an unknown message,
NaN and out-of-range thrusts, a thruster id out of 0-3) counted without a crash.

Run as a script, this file is the client (``python tests/test_imc_plant.py client PORT SCENARIO SETS``) or the
round-trip figure (``python tests/test_imc_plant.py bench [SETS]``: lock-step round trips per second)."""

from __future__ import annotations

import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest

CLIENT_ID = 0x4001  # a CCU's system id (IMC_Addressing_Scheme: 0x4000-)
WAIT = 10.0  # s a client waits for a reply: generous, the tests never time the machine
ORIGIN = (41.1855, -8.7034)  # the test mission's [origin], degrees
STATE_FIELDS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def fractions_of(k: int) -> list[float]:
    """The client's k-th set of SetThrusterActuation values (port, starboard, fore, aft; fractions of max_force)."""
    return [0.6 * math.sin(0.05 * k) + 0.2, 0.5 * math.cos(0.03 * k), 0.3 * math.sin(0.07 * k),
            -0.3 * math.sin(0.07 * k) + 0.1]


# --- the client (a separate process: imcpy and the standard library only) -----------------------------------------

def _crc16(data: bytes) -> int:
    """IMC's CRC-16 (IBM, polynomial 0x8005 reflected, initial value 0)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


class Client:
    def __init__(self, port: int) -> None:
        import imcpy

        self.imc = imcpy
        self.server = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(WAIT)

    def send(self, message) -> None:
        message.src, message.dst = CLIENT_ID, 0xFFFF
        self.sock.sendto(self.imc.Packet.serialize(message), self.server)

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.server)

    def receive(self, kind: str):
        """The next message of type ``kind`` (others skipped); a timeout is the test's failure."""
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline:
            message = self.imc.Packet.deserialize(self.sock.recv(65535))
            if message.msg_name == kind:
                return message
        raise TimeoutError(kind)

    def actuate(self, values, order=(0, 1, 2, 3)) -> None:
        for thruster in order:
            message = self.imc.SetThrusterActuation()
            message.id, message.value = thruster, values[thruster]
            self.send(message)

    def handshake(self) -> dict:
        self.send(self.imc.Heartbeat())
        announce = self.receive("Announce")
        self.receive("Heartbeat")
        return {"services": announce.services, "sys_name": announce.sys_name, "lat": announce.lat,
                "lon": announce.lon, "src": announce.src}

    def state(self) -> dict:
        message = self.receive("SimulatedState")
        return {name: getattr(message, name) for name in ("timestamp", "lat", "lon", "height", *STATE_FIELDS,
                                                          "svx", "svy", "svz")}


def client_main(port: int, scenario: str, sets: int) -> dict:
    client = Client(port)
    out = {"handshake": client.handshake(), "initial": client.state(), "states": []}
    if scenario == "burst":  # many senders (more than the clients kept), then 10,000 actuations at once
        others = []
        for _ in range(40):
            other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            other.bind(("127.0.0.1", 0))
            message = client.imc.Heartbeat()
            message.src = CLIENT_ID + 1
            other.sendto(client.imc.Packet.serialize(message), client.server)
            others.append(other)
        for k in range(10000):
            message = client.imc.SetThrusterActuation()
            message.id, message.value = k % 4, 0.5 * math.sin(k)
            client.send(message)
        time.sleep(1.0)  # the burst read (or dropped by the OS), then the last set
        client.actuate(fractions_of(0))
        for _ in range(sets):
            out["states"].append(client.state())
        for other in others:
            other.close()
        return out
    if scenario == "paced":  # one set, then silence: the states keep coming at the link's ticks
        client.actuate(fractions_of(0))
        for _ in range(sets):
            out["states"].append(client.state())
        return out
    if scenario == "garbage":
        imc = client.imc
        good = bytearray(imc.Packet.serialize(imc.Heartbeat()))
        client.raw(b"hello")  # too short
        client.raw(bytes(range(200)))  # noise
        client.raw(bytes([good[0] ^ 0xFF, good[1] ^ 0xFF]) + bytes(good[2:]))  # wrong sync
        client.raw(bytes(good[:-2]) + bytes([good[-2] ^ 1, good[-1]]))  # bad CRC
        unknown = bytearray(good)
        unknown[2:4] = struct.pack("<H", 999)  # an id no IMC message has, its CRC right
        unknown[-2:] = struct.pack("<H", _crc16(bytes(unknown[:-2])))
        client.raw(bytes(unknown))
        wrong = imc.SetThrusterActuation()
        wrong.id, wrong.value = 7, 0.5
        client.send(wrong)  # a thruster id out of 0-3
        client.send(imc.EstimatedState())  # known, not consumed in plant mode
        client.actuate([0.1, 0.1, 0.1, math.nan])  # refused whole: not finite
        out["states"].append(client.state())
        client.actuate([0.1, 1.5, 0.1, 0.1])  # refused whole: out of range
        out["states"].append(client.state())
    if scenario == "bench":  # a client that answers at once: four datagrams ready, the state only read for its kind
        imc = client.imc
        packets = []
        for thruster, value in enumerate(fractions_of(1)):
            message = imc.SetThrusterActuation()
            message.id, message.value, message.src, message.dst = thruster, value, CLIENT_ID, 0xFFFF
            packets.append(imc.Packet.serialize(message))
        send, receive, server, deserialize = client.sock.sendto, client.sock.recv, client.server, imc.Packet.deserialize
        started = time.perf_counter()
        for _ in range(sets):
            for packet in packets:
                send(packet, server)
            while deserialize(receive(65535)).msg_name != "SimulatedState":
                pass
        out["loop"] = time.perf_counter() - started
        return out
    for k in range(sets):
        order = tuple((k + i) % 4 for i in range(4))  # any order of the ids makes a set
        client.actuate(fractions_of(k), order)
        out["states"].append(client.state())
    return out


def bench_main(sets: int) -> None:
    """Lock-step round trips per second over UDP with this file's client, answering at once."""
    from maresim.link.imc_serve import ImcServer

    loaded = thrust_mission(max_time=sets * 0.01 + 1.0)
    with ImcServer(loaded, port=0, wait=30.0, idle=5.0) as server:
        thread = threading.Thread(target=server.serve)
        thread.start()
        started = time.perf_counter()
        child = run_client(server.address[1], "bench", sets)
        elapsed = time.perf_counter() - started
        server.stop()
        thread.join()
    print(f"{sets} lock-stepped round trips (4 SetThrusterActuation in, 1 SimulatedState out): "
          f"{sets / child['loop']:,.0f}/s in the client's loop ({elapsed:.2f} s with the client's start)")


# --- the tests --------------------------------------------------------------------------------------------------

def thrust_mission(max_time: float = 1.0, **sections):
    """Both parts of the one leg external with control = "thrust", at the harbour of Leixões."""
    from maresim.mission.loading import mission_from_dict

    data = {"name": "imc", "seed": 1, "max_time": max_time, "origin": {"latitude": ORIGIN[0], "longitude": ORIGIN[1]},
            "start": {"position": [2.0, -3.0, 5.0], "attitude_deg": [0.0, 0.0, 350.0]},
            "current": {"velocity": [0.1, -0.05, 0.0]},
            "legs": [{"name": "client", "vertical": {"mode": "external", "control": "thrust"},
                      "horizontal": {"mode": "external", "control": "thrust"}}], **sections}
    return mission_from_dict(data, source="imc", base_dir=None)


def run_client(port: int, scenario: str, sets: int, script: str = __file__) -> dict:
    """The client of ``script`` (this file, or another test's that imports this one's Client) in a process of its
    own: ``python SCRIPT client PORT SCENARIO SETS``, its output the JSON it prints."""
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, os.path.abspath(script), "client", str(port), scenario, str(sets)],
                          capture_output=True, text=True, timeout=120, env=environment)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    out["rate"] = sets / max(out.pop("elapsed"), 1e-9) if sets else math.nan
    out["wall"] = time.perf_counter() - started
    return out


def served(loaded, scenario: str, sets: int, script: str = __file__, **options):
    """The server in this process (a thread), the client of ``script`` in another; (server, client's output)."""
    from maresim.link.imc_serve import ImcServer

    server = ImcServer(loaded, port=0, wait=60.0, idle=30.0, **options)
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    try:
        out = run_client(server.address[1], scenario, sets, script)
    finally:
        server.stop()
        thread.join(timeout=10.0)
        server.endpoint.close()
    assert not thread.is_alive(), "the server did not stop"
    return server, out


def in_process(loaded, sets_of_fractions):
    """The Simulation flown in process with each set's thrusts (fp32 fractions x max_force) before a step."""
    import numpy as np

    from maresim.flight.simulation import Simulation

    simulation = Simulation(loaded)
    limits = [thruster.max_force for thruster in loaded.vehicle.thrusters_in_order()]
    states = [simulation.state]
    for fractions in sets_of_fractions:
        if fractions is not None:
            simulation.set_thrust([float(np.float32(f)) * limit for f, limit in zip(fractions, limits)])
        simulation.step()
        states.append(simulation.state)
        if simulation.done:
            break
    return simulation, states


def assert_state_matches(received: dict, state, origin_rad) -> None:
    import numpy as np

    assert (received["lat"], received["lon"]) == origin_rad
    assert received["height"] == 0.0
    for name in STATE_FIELDS:
        value = getattr(state, name)
        if name in ("phi", "theta", "psi"):
            value = math.remainder(value, 2.0 * math.pi)
        assert received[name] == float(np.float32(value)), (name, received[name], value, state.t)


def test_the_handshake_announces_the_service_and_the_first_state():
    """A client's first Heartbeat brings Announce (its imc+udp service at the port the OS chose, the mission's
    origin in radians, maresim's system id), a Heartbeat and the SimulatedState of t = 0 (the mission's start).

    Planted bugs it caught: no greeting to a new client (the client times out waiting for the first state); the
    origin's latitude and longitude swapped in Announce; psi sent unwrapped (6.11 rad for the start at 350 deg)."""
    loaded = thrust_mission()
    server, out = served(loaded, "roundtrip", 0)
    shake = out["handshake"]
    assert shake["services"] == f"imc+udp://127.0.0.1:{server.address[1]}/"
    assert (shake["lat"], shake["lon"]) == (math.radians(ORIGIN[0]), math.radians(ORIGIN[1]))
    assert shake["src"] == server.codec.system_id
    start = loaded.mission.start
    initial = out["initial"]
    assert [initial["x"], initial["y"], initial["z"]] == [float(value) for value in start.position]
    assert initial["psi"] == pytest.approx(math.remainder(math.radians(start.attitude_deg[2]), 2 * math.pi), abs=1e-6)


def test_a_peer_given_is_sent_everything_without_asking():
    """A --peer (a socket that never sends) gets the Announce and Heartbeat of the start and the SimulatedState of
    every tick the client's sets advance, the same states as the client's. Planted bug it caught: destinations()
    without the peers."""
    import imcpy

    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(WAIT)
    try:
        server, out = served(thrust_mission(), "roundtrip", 10, peers=[f"127.0.0.1:{peer.getsockname()[1]}"])
        names, states = [], []
        peer.settimeout(0.5)
        while True:
            try:
                message = imcpy.Packet.deserialize(peer.recv(65535))
            except socket.timeout:
                break
            names.append(message.msg_name)
            if message.msg_name == "SimulatedState":
                states.append((message.x, message.y, message.psi))
    finally:
        peer.close()
    assert names[:2] == ["Announce", "Heartbeat"]
    assert states == [(s["x"], s["y"], s["psi"]) for s in out["states"]]
    assert len(states) == 10


def test_lock_stepped_round_trips_are_the_in_process_flight():
    """Each complete set of four SetThrusterActuation (ids in a rotating order) advances the plant one control
    period and brings back the SimulatedState of the new tick: every field the in-process Simulation's state
    given the same thrusts (fp32 fractions x max_force) to float32, the origin in radians, the current (NED)
    the mission's; the run ends 'done' at max_time and its log is the in-process log bit for bit.

    Planted bugs it caught: thruster ids 0 and 1 swapped (port <-> starboard: the states part within 0.02 s);
    the latitude's sign flipped; psi sent unwrapped (the start at 350 deg)."""
    import numpy as np

    loaded = thrust_mission(max_time=1.0)
    simulation, states = in_process(loaded, (fractions_of(k) for k in range(1000)))
    assert simulation.done
    sets = len(states) - 1  # the control periods of the whole mission
    server, out = served(loaded, "roundtrip", sets)
    assert server.ended == "done"
    origin_rad = (math.radians(ORIGIN[0]), math.radians(ORIGIN[1]))
    received = [out["initial"], *out["states"]]
    assert len(received) == len(states)
    for got, state in zip(received, states):
        assert_state_matches(got, state, origin_rad)
        assert (got["svx"], got["svy"], got["svz"]) == (float(np.float32(0.1)), float(np.float32(-0.05)), 0.0)
        assert got["timestamp"] == pytest.approx(server.codec.epoch + state.t, abs=1e-6)
    flown, direct = server.link.result(), simulation.result()
    assert flown.status == direct.status == "time_limit"
    assert np.array_equal(flown.log.data, direct.log.data, equal_nan=True)
    assert server.codec.counters.sets == sets


def test_bad_input_is_counted_and_the_plant_goes_on():
    """Garbage, noise, a wrong sync, a bad CRC, an unknown message id (its CRC right), a thruster id of 7 and an
    EstimatedState are counted by reason and fly nothing; a set with a NaN and one with 1.5 are refused whole
    by the link (not finite, out of range) and advance the plant on the thrusts held (zero); the valid sets
    after them fly as in process, bit for bit.

    Planted bugs it caught: decode() catching ValueError only (imcpy raises RuntimeError: the server's thread
    dies at "hello", the client times out); the unknown id counted as a bad CRC; a refused set's thrusts applied
    clipped to [-1, 1] (the log differs)."""
    import numpy as np

    loaded = thrust_mission(max_time=0.2)
    simulation, states = in_process(loaded, [None, None, *(fractions_of(k) for k in range(1000))])
    assert simulation.done
    server, out = served(loaded, "garbage", len(states) - 3)  # the two refused sets, then valid ones to the end
    garbage = server.codec.counters.garbage
    assert sum(garbage.values()) == 5  # hello, the noise, the wrong sync, the bad CRC, the unknown id
    assert garbage["wrong sync"] >= 1 and garbage["bad crc"] == 1 and garbage["unknown message"] == 1
    assert server.codec.counters.bad_thruster_id == 1
    assert server.codec.counters.ignored["EstimatedState"] == 1
    assert server.link.counters.refused == {"not finite": 1, "out of range": 1, "malformed": 0}
    kinds = [event.kind for event in server.link.log.events]
    assert kinds.count("garbage") == 5 and kinds.count("bad thruster id") == 1
    assert server.ended == "done"
    flown = server.link.result()
    assert np.array_equal(flown.log.data, simulation.result().log.data, equal_nan=True)
    origin_rad = (math.radians(ORIGIN[0]), math.radians(ORIGIN[1]))
    for got, state in zip([out["initial"], *out["states"]], states):
        assert_state_matches(got, state, origin_rad)


def test_on_the_realtime_clock_a_silent_client_meets_the_deadman():
    """Realtime: the states come at the link's ticks without a client's trigger; one set of thrusts reaches the
    plant at the tick after it arrives and holds; then the client is silent and the deadman (0.2 s) asks for the
    mission's safe action 20 ticks after the last command reached the plant (the log's supervisor column says
    "deadman"). Every SimulatedState received is the run log's row of its time (float32).

    Planted bugs it caught: a paced actuation given to the link with the other thrusters at zero instead of held
    (the log's thrusts after the set differ from the set's); the states sent only on a lockstep trigger (the
    client times out)."""
    import numpy as np

    loaded = thrust_mission(max_time=3.0)
    server, out = served(loaded, "paced", 60, clock="realtime", deadman=0.2)
    assert server.ended == "stopped"  # by the test, once the client had its 60 states
    log = server.link.result().log
    t = np.asarray(log["t"])
    limits = [thruster.max_force for thruster in loaded.vehicle.thrusters_in_order()]
    assert server.link.counters.applied == 4  # the set's four actuations, each a command with the others held
    last = np.flatnonzero(server.link.log["applied"])[-1]
    wanted = [float(np.float32(f)) * limit for f, limit in zip(fractions_of(0), limits)]
    names = [f"f_{name}_cmd" for name in ("port", "starboard", "fore", "aft")]
    held = [np.asarray(log[name])[last + 1] for name in names]
    assert held == pytest.approx(wanted, rel=1e-12)
    tripped = np.flatnonzero(server.link.log["deadman"])
    assert list(tripped) == [last + 20]
    supervisor = np.asarray(log["supervisor"])
    assert supervisor[last + 19] == 0 and supervisor[last + 20] == log.categories["supervisor"].index("deadman")
    rows = {round(time, 6): index for index, time in enumerate(t)}
    for got in out["states"]:
        row = rows[round(got["timestamp"] - server.codec.epoch, 2)]
        for name in ("x", "y", "z", "u", "w", "r"):
            assert got[name] == float(np.float32(np.asarray(log[name])[row])), name


def test_a_burst_and_many_senders_are_bounded_and_the_newest_set_flies():
    """On the realtime clock, 40 senders besides the client (16 kept as clients, the least recently heard
    replaced) and a burst of 10,000 actuations: every actuation read is a link command, none waits past the
    queue's bound, the server keeps answering, and the set sent after the burst is the one that holds.

    Planted bug it caught: the clients not bounded (41 kept)."""
    import numpy as np

    from maresim.link.imc_serve import MAX_CLIENTS

    loaded = thrust_mission(max_time=30.0)
    server, out = served(loaded, "burst", 30, clock="realtime", deadman=math.inf)
    assert len(server.clients) == MAX_CLIENTS
    read = server.codec.counters.messages["SetThrusterActuation"]
    assert 4 < read <= 10004 and server.link.counters.received == read
    assert len(server.link.queue) <= server.link.queue.capacity
    log = server.link.result().log
    limits = [thruster.max_force for thruster in loaded.vehicle.thrusters_in_order()]
    wanted = [float(np.float32(f)) * limit for f, limit in zip(fractions_of(0), limits)]
    held = [np.asarray(log[f"f_{name}_cmd"])[-1] for name in ("port", "starboard", "fore", "aft")]
    assert held == pytest.approx(wanted, rel=1e-12)


def test_a_mission_without_thrust_legs_is_refused():
    """Plant mode needs a leg with an external part of control = "thrust"; a mission of velocity references only is
    refused with the reason. Planted bug it caught: require_thrust_legs accepting any external part."""
    from maresim.errors import InputError
    from maresim.link.imc_serve import ImcServer
    from maresim.mission.loading import mission_from_dict

    loaded = mission_from_dict({
        "name": "velocity", "seed": 1, "max_time": 1.0,
        "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
        "legs": [{"name": "client", "horizontal": {"mode": "external"}}]}, source="velocity", base_dir=None)
    with pytest.raises(InputError, match='control = "thrust"'):
        ImcServer(loaded, port=0)


if __name__ == "__main__":
    if sys.argv[1] == "client":
        started = time.perf_counter()
        result = client_main(int(sys.argv[2]), sys.argv[3], int(sys.argv[4]))
        result["elapsed"] = time.perf_counter() - started
        print(json.dumps(result))
    elif sys.argv[1] == "bench":
        bench_main(int(sys.argv[2]) if len(sys.argv) > 2 else 5000)
