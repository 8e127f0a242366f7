"""The link between a Simulation and a client's software: commands in, at the clock's ticks (docs/sil.md).

A protocol's codec only translates: its messages become ``Link.command(...)`` calls and its state messages read
``Link.state``; the link owns the clock (maresim.link.clock), the deliberate delay (maresim.link.delay), the
bounded queue (maresim.link.command_queue), the refusals (maresim.link.commands), the deadman
(maresim.link.deadman) and its log (maresim.link.link_log). It never prints and never opens a socket.

What a tick is: the plant's next control period, flown with the commands due by its time applied first (each
held until another replaces it, a zero-order hold). In lockstep the client triggers it (``advance``); paced, the
wall clock does (``tick`` sleeps to its deadline, ``run`` flies them all). Every time of the link (stamps,
delays, ages, the deadman) is mission time, which is wall time times the clock's rate on a paced link.
"""

from __future__ import annotations

import math

from ..errors import InputError, MaresimError, describe_value
from ..flight.simulation import Simulation
from .clock import Clock, Pacer, TimeSource, WallTime
from .command_queue import DEFAULT_CAPACITY, CommandQueue
from .commands import Command, CommandBounds, judge
from .counters import LinkCounters
from .deadman import Deadman, checked_timeout
from .delay import CommandDelay
from .link_log import LinkEvent, LinkLog


def external_legs(simulation: Simulation) -> frozenset[int]:
    """The legs with an external part (the ones a client commands); none is an InputError."""
    legs = frozenset(index for index, leg in enumerate(simulation.loaded.mission.legs)
                     if any(part is not None and part.mode == "external" for part in (leg.horizontal, leg.vertical)))
    if not legs:
        raise InputError(["legs: no leg has an external part, so a link's commands would reach nothing; give at least "
                          "one leg horizontal = { mode = \"external\" } and/or vertical = { mode = \"external\" } "
                          "(with control = \"thrust\" for thrusts)"],
                         source=f"Link: mission {simulation.loaded.mission.name!r}")
    return legs


class Link:
    """``simulation`` flown on ``clock`` ("lockstep", "realtime", or "scaled" at ``rate``: mission seconds per wall
    second), its commands delayed by ``latency`` plus a jitter in [0, ``jitter``) s drawn from the mission's seed,
    at most ``queue`` of them waiting; ``deadman`` s without a command on an external leg aborts the mission
    (None: 1 s on a paced clock, none in lockstep; math.inf: none). ``time_source`` is the wall clock of a paced
    link (``now()``, ``sleep(s)``; WallTime by default). ``external=False`` is for a run flown by its own legs
    whose client rewrites them (maresim.link.vehicle): no external leg needed, and the deadman watches none."""

    def __init__(self, simulation: Simulation, *, clock: str = "lockstep", rate: float = 1.0,
                 deadman: float | None = None, latency: float = 0.0, jitter: float = 0.0,
                 queue: int = DEFAULT_CAPACITY, time_source: TimeSource | None = None, external: bool = True) -> None:
        if not isinstance(simulation, Simulation):
            raise InputError([f"simulation = {describe_value(simulation)}: must be a maresim.Simulation"],
                             source="Link")
        if simulation.done:
            raise InputError(["simulation: it has ended; a link needs a run still flying"], source="Link")
        self.simulation = simulation
        self.clock = Clock.checked(clock, rate)
        self.deadman = Deadman(checked_timeout(deadman, self.clock.paced))
        self.delay = CommandDelay(latency, jitter, simulation.loaded.mission.seed)
        self.queue = CommandQueue(queue)
        #: What a command may carry (the vehicle's bounds): a codec scales normalised thrusts by bounds.thrust.
        self.bounds = CommandBounds.of(simulation.loaded)
        self.counters = LinkCounters()
        self.log = LinkLog()
        self._external_legs = external_legs(simulation) if external else frozenset()
        self._pacer = Pacer(self.clock.rate, simulation.control_period, time_source or WallTime()) \
            if self.clock.paced else None
        self._ticks = 0  # ticks this link has flown
        self._stamp = math.nan  # when the newest command to reach the plant arrived
        self._append = self.log.appenders()
        self._stopping = False

    # --- the clock ---------------------------------------------------------------------------------------------
    def now(self) -> float:
        """The link's time (mission s): the next tick's in lockstep (or before a paced clock starts), else the
        mission time the wall clock stands for."""
        pacer = self._pacer
        return pacer.mission_now() if pacer is not None and pacer.started else self.simulation.t

    def start(self) -> None:
        """Start a paced link's clock now (the next tick is due at once); tick() and run() start it if need be."""
        if self._pacer is not None and not self._pacer.started:
            self._pacer.start(self.simulation.t)
            self._ticks = 0

    def seconds_to_next_tick(self) -> float:
        """Wall seconds until the next tick is due (0 when due or late; always 0 in lockstep): what a codec waits
        for its socket before calling tick()."""
        if self._pacer is None:
            return 0.0
        self.start()
        return max(0.0, self._pacer.deadline(self._ticks) - self._pacer.source.now())

    # --- commands ----------------------------------------------------------------------------------------------
    def command(self, *, u=None, r=None, w=None, q=None, thrust=None) -> bool:
        """A command from the client, stamped with the link's time: references for the external parts (u, w m/s;
        r, q rad/s; those not given hold) and/or four thrusts (N: port, starboard, fore, aft) for the parts with
        control = "thrust". True if accepted (it reaches the plant at the first tick at or after its stamp plus
        the delay); False if refused (not finite, out of the vehicle's bounds, malformed: counted and logged as
        an event, nothing of it applied) or the run has ended. Never raises for what a client sent. Safe to call
        from another thread than the one flying the ticks."""
        with self.queue.lock:
            counters = self.counters
            counters.received += 1
            if self.simulation.done:
                counters.after_end += 1
                return False
            references, thrusts, refusal, message = judge(self.bounds, (u, r, w, q), thrust)
            stamp = self.now()
            if refusal is not None:
                counters.refused[refusal] += 1
                self.log.events.append(LinkEvent(stamp, refusal, message))
                return False
            due = max(stamp + self.delay.draw(), self.queue.last_due)
            if self.queue.put(Command(stamp, due, references, thrusts)):
                counters.dropped += 1
                self.log.events.append(LinkEvent(stamp, "dropped", f"the queue was full ({self.queue.capacity} "
                                                                   f"commands): the oldest was dropped unflown"))
            counters.accepted += 1
            return True

    # --- the ticks ---------------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Whether the run has ended."""
        return self.simulation.done

    @property
    def state(self):
        """The state at the next tick (Simulation.state)."""
        return self.simulation.state

    def _fly(self, lateness: float) -> None:
        """One tick: the commands due by its time into the plant, the deadman, the link's row, the plant on."""
        simulation = self.simulation
        t = simulation.t
        due = self.queue.take_due(t)
        if due:
            for command in due:
                u, r, w, q = command.references
                if u is not None or r is not None or w is not None or q is not None:
                    simulation.set_references(u=u, r=r, w=w, q=q)
                if command.thrust is not None:
                    simulation.set_thrust(command.thrust)
            self.counters.applied += len(due)
            self._stamp = due[-1].stamp
            self.deadman.heard(t)
        deadman = self.deadman
        # the leg is read only when the silence has lasted the deadman's time (NaN before the first command)
        tripped = t - deadman.last_heard >= deadman.timeout - 1e-9 and deadman.trips(
            t, simulation.leg in self._external_legs)
        if tripped:
            self._trip(t)
        at, age, applied, late, mark = self._append
        at(t)
        age(t - self._stamp)
        applied(len(due))
        late(lateness)
        mark(1.0 if tripped else 0.0)
        self._ticks += 1
        simulation.step()

    def _trip(self, t: float) -> None:
        silence = self.deadman.silence(t)
        action = self.simulation.loaded.mission.safety.action
        if self.simulation.abort("deadman"):
            message = (f"no command for {silence:.3f} s (deadman {self.deadman.timeout:g} s): the mission's safe "
                       f"action ({action}) flies from t = {t:.2f} s")
        else:
            message = f"no command for {silence:.3f} s (deadman {self.deadman.timeout:g} s); an abort was under way"
        self.log.events.append(LinkEvent(t, "deadman", message))

    def _check_going(self) -> None:
        if self.simulation.done:
            raise MaresimError("the simulation has ended; read link.simulation.result()")

    def advance(self, ticks: int = 1) -> None:
        """Lockstep: fly ``ticks`` control periods now (fewer if the run ends), each with the commands due by its
        time. The trigger of a lock-stepped tick."""
        if self._pacer is not None:
            raise MaresimError(f"advance() is the trigger of a lock-stepped link; this one runs on the "
                               f"{self.clock.kind} clock: tick() or run()")
        if isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 0:
            raise InputError([f"ticks = {describe_value(ticks)}: must be a whole number >= 0"], source="Link.advance")
        self._check_going()
        fly, simulation = self._fly, self.simulation
        for _ in range(ticks):
            if simulation.done:
                break
            fly(math.nan)

    def tick(self) -> None:
        """The next tick: paced, once its deadline has come (sleeping until then), its lateness logged; in
        lockstep, at once (advance())."""
        self._check_going()
        pacer = self._pacer
        if pacer is None:
            self._fly(math.nan)
            return
        self.start()
        self._fly(pacer.wait(self._ticks))

    def run(self, until: float | None = None) -> Link:
        """Fly ticks until the run ends, ``stop()`` is called (from another thread), or the next tick's time
        reaches ``until`` (mission s). Paced, each at its deadline."""
        self._stopping = False
        simulation = self.simulation
        while not simulation.done and not self._stopping and (until is None or simulation.t < until - 1e-9):
            self.tick()
        return self

    def stop(self) -> None:
        """Make run() return after its current tick (safe from another thread)."""
        self._stopping = True

    def result(self):
        """The run as flown (Simulation.result())."""
        return self.simulation.result()
