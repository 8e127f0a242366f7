"""IMC over UDP, vehicle mode (maresim.link.imc_serve, maresim.link.imc_vehicle, maresim.link.vehicle): a DUNE-like
console in a separate process, built on imcpy (test_imc_plant's Client), on 127.0.0.1. The handshake; DesiredZ,
DesiredHeading and DesiredSpeed held, judged on the true state; a plan of a Goto and a StationKeeping flown end to
end, judged on the true state against the plan's points (the console computes their lat/lon itself, on WGS 84);
FollowReference; lock-step determinism against the commander flown in process; bad input counted and answered.

Run as a script, this file is the console (``python tests/test_imc_vehicle.py client PORT SCENARIO TRIGGERS``)."""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import pytest

from test_imc_plant import CLIENT_ID, ORIGIN, Client, served

HEADING_DEG = 60.0  # the DesiredHeading, sent in radians
DEPTH, SPEED = 4.0, 0.5  # the DesiredZ (m), DesiredSpeed (m/s)
GOTO = (30.0, -20.0)  # the Goto's point, m north and east of the origin
STATION = (40.0, -15.0)  # the StationKeeping's point
GOTO_DEPTH, STATION_RADIUS, STATION_DURATION = 3.0, 3.0, 20.0
WGS84_A, WGS84_E2 = 6_378_137.0, 6.69437999014e-3


def lat_lon_of(north: float, east: float) -> tuple[float, float]:
    """The console's own conversion (rad) of NED offsets from ORIGIN: WGS 84's radii of curvature at the origin
    (meridian M, prime vertical N; Fossen, Handbook of Marine Craft Hydrodynamics, sec. 2.2.1, flat Earth)."""
    lat0, lon0 = math.radians(ORIGIN[0]), math.radians(ORIGIN[1])
    s2 = math.sin(lat0) ** 2
    meridian = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    normal = WGS84_A / math.sqrt(1 - WGS84_E2 * s2)
    return lat0 + north / meridian, lon0 + east / (normal * math.cos(lat0))


# --- the console (a separate process: imcpy and the standard library only) ----------------------------------------

class Console(Client):
    def estimated(self) -> dict:
        message = self.receive("EstimatedState")
        return {name: getattr(message, name) for name in ("timestamp", "lat", "lon", "x", "y", "z", "psi", "depth")}

    def trigger(self) -> dict:
        """One lockstep trigger (a Heartbeat): the EstimatedState, VehicleState and PlanControlState back."""
        self.send(self.imc.Heartbeat())
        state = self.estimated()
        vehicle = self.receive("VehicleState")
        plan = self.receive("PlanControlState")
        return {**state, "op_mode": int(vehicle.op_mode), "plan_state": int(plan.state), "man_id": plan.man_id,
                "outcome": int(plan.last_outcome), "man_type": int(plan.man_type)}

    def setpoints(self) -> None:
        imc = self.imc
        z = imc.DesiredZ()
        z.value, z.z_units = DEPTH, imc.ZUnits.DEPTH
        heading = imc.DesiredHeading()
        heading.value = math.radians(HEADING_DEG)
        speed = imc.DesiredSpeed()
        speed.value, speed.speed_units = SPEED, imc.SpeedUnits.METERS_PS
        for message in (z, heading, speed):
            self.send(message)

    def goto(self, north: float, east: float, speed: float = 1.0, z: float = GOTO_DEPTH):
        imc = self.imc
        goto = imc.Goto()
        goto.lat, goto.lon = lat_lon_of(north, east)
        goto.z, goto.z_units, goto.speed, goto.speed_units = z, imc.ZUnits.DEPTH, speed, imc.SpeedUnits.METERS_PS
        return goto

    def station(self, north: float, east: float):
        imc = self.imc
        station = imc.StationKeeping()
        station.lat, station.lon = lat_lon_of(north, east)
        station.z, station.z_units, station.speed = GOTO_DEPTH, imc.ZUnits.DEPTH, 0.8
        station.speed_units, station.radius, station.duration = imc.SpeedUnits.METERS_PS, STATION_RADIUS, \
            int(STATION_DURATION)
        return station

    def start(self, plan_id: str, maneuvers, request_id: int = 1, transitions=True):
        """PlanControl START of a PlanSpecification of ``maneuvers`` ((id, message) pairs, in order); the reply."""
        imc = self.imc
        spec = imc.PlanSpecification()
        spec.plan_id, spec.start_man_id = plan_id, maneuvers[0][0]
        for name, data in maneuvers:
            item = imc.PlanManeuver()
            item.maneuver_id, item.data = name, data
            spec.maneuvers.append(item)
        if transitions:
            for (source, _), (dest, _) in zip(maneuvers, maneuvers[1:]):
                transition = imc.PlanTransition()
                transition.source_man, transition.dest_man, transition.conditions = source, dest, "ManeuverIsDone"
                spec.transitions.append(transition)
        return self.request(imc.PlanControl.OperationEnum.START, plan_id, spec, request_id)

    def request(self, op, plan_id: str, arg=None, request_id: int = 1) -> dict:
        imc = self.imc
        control = imc.PlanControl()
        control.type, control.op, control.request_id, control.plan_id = imc.PlanControl.TypeEnum.REQUEST, op, \
            request_id, plan_id
        if arg is not None:
            control.arg = arg
        self.send(control)
        while True:
            reply = self.receive("PlanControl")
            if int(reply.type) != int(imc.PlanControl.TypeEnum.REQUEST):
                return {"type": int(reply.type), "info": reply.info, "request_id": int(reply.request_id),
                        "plan_id": reply.plan_id}


def client_main(port: int, scenario: str, triggers: int) -> dict:
    console = Console(port)
    imc = console.imc
    out = {"handshake": console.handshake(), "initial": console.estimated(), "states": []}
    if scenario == "setpoints":
        console.setpoints()
        out["states"] = [console.trigger() for _ in range(triggers)]
    elif scenario == "paced":  # scaled clock: setpoints, then the EstimatedStates as they come
        console.setpoints()
        out["states"] = [console.estimated() for _ in range(triggers)]
    elif scenario == "plan":
        out["reply"] = console.start("survey", [("go", console.goto(*GOTO)), ("keep", console.station(*STATION))])
        for _ in range(triggers):
            out["states"].append(console.trigger())
            if out["states"][-1]["plan_state"] == int(imc.PlanControlState.StateEnum.READY):
                break
    elif scenario == "follow":
        follow = imc.FollowReference()
        follow.control_src, follow.control_ent, follow.timeout = CLIENT_ID, 0xFF, 10.0
        out["reply"] = console.request(imc.PlanControl.OperationEnum.START, "follow", follow)
        reference = imc.Reference()
        reference.flags = imc.Reference.FlagsBits.LOCATION | imc.Reference.FlagsBits.Z | imc.Reference.FlagsBits.SPEED
        reference.lat, reference.lon = lat_lon_of(-15.0, 10.0)
        z, speed = imc.DesiredZ(), imc.DesiredSpeed()
        z.value, z.z_units, speed.value, speed.speed_units = 2.0, imc.ZUnits.DEPTH, 1.0, imc.SpeedUnits.METERS_PS
        reference.z, reference.speed = z, speed
        console.send(reference)
        out["states"] = [console.trigger() for _ in range(triggers)]
        reference.flags = int(reference.flags) | imc.Reference.FlagsBits.MANDONE
        console.send(reference)
        out["states"].append(console.trigger())
        out["states"].append(console.trigger())
    elif scenario == "burst":  # 10,000 DesiredZ at once, then (after a second) the one that holds
        z = imc.DesiredZ()
        z.z_units = imc.ZUnits.DEPTH
        for k in range(10000):
            z.value = float(k % 7)
            console.send(z)
        time.sleep(1.0)
        z.value = 3.0
        console.send(z)
        out["states"] = [console.trigger() for _ in range(triggers)]
    elif scenario == "bad":
        console.raw(b"not imc at all")
        for value, units in ((math.nan, imc.ZUnits.DEPTH), (500.0, imc.ZUnits.DEPTH), (2.0, imc.ZUnits.ALTITUDE)):
            z = imc.DesiredZ()
            z.value, z.z_units = value, units
            console.send(z)
        speed = imc.DesiredSpeed()
        speed.value, speed.speed_units = 100.0, imc.SpeedUnits.RPM
        console.send(speed)
        heading = imc.DesiredHeading()
        heading.value = math.inf
        console.send(heading)
        loiter = imc.Loiter()
        nan_goto = console.goto(*GOTO)
        nan_goto.lat = math.nan
        deep = console.goto(*GOTO, z=1000.0)
        empty = imc.PlanManeuver()  # a maneuver without its data
        empty.maneuver_id = "void"
        spec = imc.PlanSpecification()
        spec.plan_id, spec.start_man_id = "void", "void"
        spec.maneuvers.append(empty)
        out["void"] = console.request(imc.PlanControl.OperationEnum.START, "void", spec, 7)
        replies = [console.start("loiter", [("a", loiter)], 1), console.start("nan", [("a", nan_goto)], 2),
                   console.start("deep", [("a", deep)], 3),
                   console.start("fast", [("a", console.goto(*GOTO, speed=9.0))], 4),
                   console.request(imc.PlanControl.OperationEnum.STOP, "none", None, 5),
                   console.request(imc.PlanControl.OperationEnum.GET, "none", None, 6)]
        reference = imc.Reference()
        reference.flags = imc.Reference.FlagsBits.LOCATION
        reference.lat, reference.lon = lat_lon_of(1.0, 1.0)
        console.send(reference)  # no FollowReference running
        out["replies"] = replies
        out["states"] = [console.trigger() for _ in range(triggers)]
    return out


# --- the tests --------------------------------------------------------------------------------------------------

def vehicle_mission(max_time: float = 60.0, **sections):
    """A mission for vehicle mode: its legs are not flown (the console's are), its start, origin, current are."""
    from maresim.mission.loading import mission_from_dict

    data = {"name": "imcvehicle", "seed": 1, "max_time": max_time,
            "origin": {"latitude": ORIGIN[0], "longitude": ORIGIN[1]},
            "start": {"position": [0.0, 0.0, 0.5], "attitude_deg": [0.0, 0.0, 0.0]},
            "current": {"velocity": [0.1, -0.05, 0.0]},
            "legs": [{"name": "unused", "vertical": {"mode": "depth", "depth": 1.0}}], **sections}
    return mission_from_dict(data, source="imcvehicle", base_dir=None)


def serve_vehicle(loaded, scenario: str, triggers: int, **options):
    return served(loaded, scenario, triggers, __file__, mode="vehicle", **options)


def test_setpoints_are_held_and_the_estimate_published():
    """The handshake brings Announce (imc+udp service), Heartbeat and the EstimatedState of the start; DesiredZ 4 m,
    DesiredHeading 60 deg (sent in rad), DesiredSpeed 0.5 m/s are flown by the depth controller and the heading
    hold: after 30 s the true depth, heading and surge are the setpoints. Each EstimatedState carries the origin
    and the estimate's offsets (the true state here: exact instruments), 5 ticks apart in lockstep.

    Planted bugs it caught: DesiredHeading's value read as degrees (math.radians of it: the heading stays ~1 deg);
    the depth setpoint written into the hold after the plan only (the depth stays at 0.5 m); EstimatedState's x
    and y swapped."""
    loaded = vehicle_mission(max_time=40.0)
    server, out = serve_vehicle(loaded, "setpoints", 600)
    assert out["handshake"]["services"] == f"imc+udp://127.0.0.1:{server.address[1]}/"
    assert out["initial"]["z"] == pytest.approx(0.5) and out["initial"]["timestamp"] == server.codec.epoch
    state = server.link.simulation.state  # the truth, at the last trigger's tick
    assert state.t == pytest.approx(600 * 5 * server.link.simulation.control_period)
    assert state.z == pytest.approx(DEPTH, abs=0.15)
    assert math.degrees(math.remainder(state.psi, 2 * math.pi)) == pytest.approx(HEADING_DEG, abs=3.0)
    assert state.u == pytest.approx(SPEED, abs=0.05)
    last = out["states"][-1]
    assert (last["lat"], last["lon"]) == pytest.approx((math.radians(ORIGIN[0]), math.radians(ORIGIN[1])))
    assert (last["x"], last["y"], last["z"]) == pytest.approx((state.x, state.y, state.z), abs=1e-4)
    assert last["op_mode"] == 4  # EXTERNAL: a console's setpoints
    stamps = np.diff([s["timestamp"] for s in out["states"]])
    assert stamps == pytest.approx(0.05, abs=1e-6)
    assert server.commander.counters.setpoints == 3


def test_the_estimated_state_is_the_estimate_the_controllers_read():
    """With [positioning] (fixes of 2 m sigma) and noisy depth, the EstimatedState's x, y, z are the navigation's
    estimate and the measured depth (Simulation.state.measured, to fp32), not the truth they differ from. Planted
    bug it caught: the true state published (x, y off the estimate by the filter's error)."""
    loaded = vehicle_mission(max_time=20.0, positioning={"rate_hz": 1.0, "sigma": 2.0},
                             sensors={"depth": {"sigma": 0.05}})
    server, out = serve_vehicle(loaded, "setpoints", 200)
    state = server.link.simulation.state
    x, y, z = state.measured[:3]
    last = out["states"][-1]
    assert (last["x"], last["y"], last["z"]) == (float(np.float32(x)), float(np.float32(y)), float(np.float32(z)))
    assert math.hypot(x - state.x, y - state.y) > 0.05  # the estimate is not the truth here


def test_a_plan_of_a_goto_and_a_station_keeping_is_flown_end_to_end():
    """PlanControl START of a Goto (30 m N, 20 m W, 3 m deep) then a StationKeeping at 40 m N, 15 m W (radius 3 m,
    20 s), in a 0.11 m/s current: the reply is SUCCESS; on the true state the vehicle comes within the Goto's 2 m
    of its point during the Goto, then stays within the station's radius of its point for the whole hold, and the
    PlanControlState ends READY with the outcome SUCCESS, the VehicleState MANEUVER meanwhile.

    Planted bugs it caught: north and east swapped in the lat/lon conversion (the vehicle goes to 20 m S, 30 m E);
    the transitions ignored, the maneuvers flown in reverse order (the station first)."""
    loaded = vehicle_mission(max_time=200.0)
    server, out = serve_vehicle(loaded, "plan", 3000)
    assert out["reply"]["type"] == 1 and out["reply"]["plan_id"] == "survey", out["reply"]
    states = out["states"]
    assert states[-1]["plan_state"] == 1 and states[-1]["outcome"] == 1, states[-1]  # READY, SUCCESS
    assert {s["man_id"] for s in states} >= {"go", "keep"}
    assert 3 in {s["op_mode"] for s in states}  # MANEUVER
    result = server.result()
    legs = {leg.name: leg for leg in result.legs}
    log = result.log.frame() if hasattr(result.log, "frame") else result.log
    t, x, y = (np.asarray(log[name]) for name in ("t", "x", "y"))
    go = legs["survey go"]
    assert go.start_time < legs["survey keep approach"].start_time
    during = (t >= go.start_time) & (t <= go.end_time)
    assert np.min(np.hypot(x[during] - GOTO[0], y[during] - GOTO[1])) <= 2.0
    hold = legs["survey keep hold"]
    assert hold.end_time - hold.start_time == pytest.approx(STATION_DURATION, abs=0.02)
    holding = (t >= hold.start_time) & (t <= hold.end_time)
    assert holding.sum() > 10
    assert np.max(np.hypot(x[holding] - STATION[0], y[holding] - STATION[1])) <= STATION_RADIUS
    assert result.log["z"][holding] == pytest.approx(GOTO_DEPTH, abs=0.3)
    assert server.commander.plan.outcome == "success"


def test_follow_reference_goes_to_each_reference_until_done():
    """A FollowReference started by PlanControl, then a Reference (15 m S, 10 m E, 2 m deep, 1 m/s): the true state
    reaches it; the Reference flagged MANDONE ends the maneuver (the plan READY, SUCCESS). Planted bug it caught:
    the Reference's location not passed on (the vehicle holds where the maneuver began)."""
    loaded = vehicle_mission(max_time=120.0)
    server, out = serve_vehicle(loaded, "follow", 800)
    assert out["reply"]["type"] == 1, out["reply"]  # SUCCESS
    state = server.link.simulation.state
    assert math.hypot(state.x + 15.0, state.y - 10.0) <= 2.5
    assert state.z == pytest.approx(2.0, abs=0.3)
    assert out["states"][-1]["plan_state"] == 1 and out["states"][-1]["outcome"] == 1


def test_lock_stepped_setpoints_fly_the_commander_in_process_bit_for_bit():
    """The run log of the setpoints scenario over IMC is, bit for bit, that of a VehicleCommander given the same
    setpoints (DesiredZ's fp32 value) before its first step, stepped 5 ticks a trigger. Planted bug it caught: a
    trigger advancing 1 tick (trigger_ticks ignored)."""
    from maresim.link.vehicle import VehicleCommander

    loaded = vehicle_mission(max_time=10.0)
    server, out = serve_vehicle(loaded, "setpoints", 150)
    commander = VehicleCommander(loaded)
    commander.set_depth(float(np.float32(DEPTH)))
    commander.set_heading(math.radians(HEADING_DEG))
    commander.set_speed(SPEED)
    commander.simulation.step(150 * 5)
    served_log, here = server.result().log, commander.result().log
    assert np.array_equal(np.asarray(served_log.data), np.asarray(here.data), equal_nan=True)


def test_a_paced_serve_publishes_the_estimate_at_20_hz_of_mission_time():
    """On the scaled clock (x20) the EstimatedStates come without triggers, 0.05 s of mission time apart, and the
    setpoints are flown (the depth moving to 4 m). Planted bug it caught: every tick's state sent (0.01 s apart)."""
    loaded = vehicle_mission(max_time=600.0)  # 30 s of wall time at most: the console's start is in it
    server, out = serve_vehicle(loaded, "paced", 300, clock="scaled", rate=20.0)
    stamps = np.diff([s["timestamp"] for s in out["states"]])
    assert np.median(stamps) == pytest.approx(0.05, abs=1e-6)
    assert out["states"][-1]["z"] > 1.5 and out["initial"]["z"] == pytest.approx(0.5, abs=0.05)


def test_bad_commands_and_plans_are_refused_counted_and_answered():
    """Garbage, DesiredZ NaN / 500 m / in altitude, DesiredSpeed in RPM, DesiredHeading infinite, plans of a Loiter,
    a Goto with a NaN latitude, one 1000 m deep, one at 9 m/s, a STOP with no plan, a GET, a Reference with no
    FollowReference, a plan whose maneuver has no data: each counted by its reason, every plan request answered
    FAILURE with the reason; the vehicle still serves (triggers answered), holding the start. Planted bugs it
    caught: the depth range unchecked (the 500 m setpoint flown); a refused plan not answered (the console times
    out)."""
    loaded = vehicle_mission(max_time=10.0)
    server, out = serve_vehicle(loaded, "bad", 20)
    replies = out["replies"]
    assert [r["type"] for r in replies] == [2] * 6  # FAILURE
    assert [r["request_id"] for r in replies] == [1, 2, 3, 4, 5, 6]
    assert "Loiter is not one of" in replies[0]["info"]
    assert "must be finite" in replies[1]["info"]
    assert "depth = 1000 m: must be in [0, 100] m" in replies[2]["info"]
    assert "speed = 9 m/s" in replies[3]["info"]
    assert "no plan is executing" in replies[4]["info"]
    assert out["void"]["type"] == 2 and "malformed" in out["void"]["info"], out["void"]
    refused = server.commander.counters.refused
    assert refused == {"unknown maneuver": 1, "not finite": 3, "out of range": 3, "bad plan": 4,
                       "no legs left": 0, "not running": 2, "ended": 0}, refused
    assert server.codec.counters.garbage["malformed"] + server.codec.counters.garbage["too short"] \
        + server.codec.counters.garbage["wrong sync"] == 1
    assert len(out["states"]) == 20 and not server.link.done
    assert server.link.simulation.state.z == pytest.approx(0.5, abs=0.1)
    assert server.commander.counters.setpoints == 0 and server.commander.counters.plans == 0



def test_a_burst_of_10000_setpoints_is_taken_and_the_newest_holds():
    """10,000 DesiredZ in one burst (the OS may drop some), then DesiredZ 3 m: no crash or hang, every one read is
    a setpoint, and the true depth goes to the newest (3 m). Planted bug it caught: only the first setpoint written
    into the hold (the later ones counted, not flown: the depth stays at the burst's first, 0 m)."""
    loaded = vehicle_mission(max_time=60.0)
    server, out = serve_vehicle(loaded, "burst", 400)
    assert len(out["states"]) == 400
    read = server.codec.counters.messages["DesiredZ"]
    assert 1 < read <= 10001 and server.commander.counters.setpoints == read
    assert server.link.simulation.state.z == pytest.approx(3.0, abs=0.15)


def test_a_plan_that_does_not_fit_in_the_run_and_a_mode_change_of_the_active_leg_are_refused():
    """In process: a commander of 4 legs takes a Goto (a leg and a hold after it) but not then a StationKeeping (two
    legs and a hold: "no legs left", counted, nothing written); Simulation.write_leg refuses to change the active
    leg's modes (its memory would be another mode's); once the run has ended every command is refused ("ended").
    Planted bug it caught: the slots left counted from the first
    slot rather than the active leg's next (the StationKeeping accepted, written past the table's end)."""
    from maresim.errors import InputError
    from maresim.link.vehicle import Maneuver, PlanRefused, VehicleCommander

    commander = VehicleCommander(vehicle_mission(max_time=5.0), slots=4)
    commander.start_plan("one", [Maneuver("goto", "g", 5.0, 5.0, 1.0, 0.5)])
    commander.simulation.step(2)
    assert commander.simulation.leg == 1
    with pytest.raises(PlanRefused, match="do not fit in the 2 legs left"):
        commander.start_plan("two", [Maneuver("station_keeping", "s", 5.0, 5.0, 1.0, 0.5, radius=2.0)])
    assert commander.counters.refused["no legs left"] == 1 and commander.plan.plan_id == "one"
    hold = commander.simulation.loaded.mission.legs[0]
    with pytest.raises(InputError, match="may be rewritten with its own modes only"):
        commander.simulation.write_leg(1, hold)
    commander.simulation.run()  # to max_time: then every command is refused, "ended", never raised otherwise
    for command in (lambda: commander.set_depth(2.0), commander.stop_plan,
                    lambda: commander.start_plan("late", [Maneuver("goto", "g", 1.0, 1.0, 1.0, 0.5)])):
        with pytest.raises(PlanRefused, match="the run has ended"):
            command()
    assert commander.counters.refused["ended"] == 3


if __name__ == "__main__":
    if sys.argv[1] == "client":
        started = time.perf_counter()
        result = client_main(int(sys.argv[2]), sys.argv[3], int(sys.argv[4]))
        result["elapsed"] = time.perf_counter() - started
        print(json.dumps(result))
