"""The supervisor block: the mission's [safety] limits checked every tick on what the vehicle knows (the
measured depth, the estimate's uncertainty, a thruster fault); on a breach the leg ends, the safe action
flies (maresim.sim.controllers), and the run ends once the vehicle is near the surface or the safe action
has lasted [safety] safe_duration. An abort may also be asked from outside the loop (request_abort: a link's
deadman, maresim.link), with its own verdict; it starts at the next tick as the supervisor's own do."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..layout import Fields
from ..model.state import State
from ..navigation.estimator import largest_position_variance
from .block import Block
from .environment import EnvironmentState
from .settings import Settings
from .tables import Column

#: The supervisor's verdicts, as logged in the supervisor column.
SUPERVISOR_NAMES = ("normal", "depth limit", "position uncertainty", "thruster fault", "deadman")
SAFE, DEPTH_LIMIT, UNCERTAIN, THRUSTER_FAULT, DEADMAN = 0, 1, 2, 3, 4
#: The verdicts an abort asked from outside the loop may carry (request_abort), by name: DEADMAN, a link's client
#: silent for too long (maresim.link).
REQUESTED_VERDICTS = {"deadman": DEADMAN}
#: After an abort the loop flies the safe action until the vehicle is this shallow (m), or SAFE_DURATION.
SURFACED_DEPTH = 0.3


class SupervisorState(Fields):
    VERDICT = 1  # SAFE until an abort, then why
    ABORT_TIME = 1  # NaN while an abort asked from outside waits for its tick (request_abort)
    ABORTED_NOW = 1  # 1 on the tick of the abort (the leg sequence ends the leg)
    SAFE_ACTION_OVER = 1  # 1 once the safe action has ended (the leg sequence ends the run)


@inline_kernel
def start(supervisor):
    supervisor[SupervisorState.VERDICT] = SAFE


@inline_kernel
def tick(t, row, nav, settings, positioning, estimator, covariance, environment, supervisor):
    """The verdict of the tick (logged): an abort on a breach of the limits; once aborted, whether the safe
    action is over (the vehicle near the surface, or safe_duration flown)."""
    verdict = int(supervisor[SupervisorState.VERDICT])
    supervisor[SupervisorState.ABORTED_NOW] = 0.0
    if verdict == SAFE:
        if nav[State.Z] > settings[Settings.MAX_DEPTH]:
            verdict = DEPTH_LIMIT
        elif positioning and largest_position_variance(estimator, covariance) > settings[Settings.MAX_SIGMA] ** 2:
            verdict = UNCERTAIN
        elif environment[EnvironmentState.FAULT_NOW] == 1.0 and settings[Settings.ABORT_ON_FAULT] == 1.0:
            verdict = THRUSTER_FAULT
        if verdict != SAFE:
            supervisor[SupervisorState.VERDICT], supervisor[SupervisorState.ABORT_TIME] = verdict, t
            supervisor[SupervisorState.ABORTED_NOW] = 1.0
    elif supervisor[SupervisorState.ABORT_TIME] != supervisor[SupervisorState.ABORT_TIME]:  # NaN: asked from
        # outside (request_abort), it starts now; checked only once aborted, so a mission that never is pays nothing
        supervisor[SupervisorState.ABORT_TIME], supervisor[SupervisorState.ABORTED_NOW] = t, 1.0
    elif nav[State.Z] <= SURFACED_DEPTH or t - supervisor[SupervisorState.ABORT_TIME] >= settings[Settings.SAFE_DURATION]:
        supervisor[SupervisorState.SAFE_ACTION_OVER] = 1.0
    row[Column.SUPERVISOR] = verdict


def request_abort(supervisor, verdict: int) -> bool:
    """Ask for an abort with ``verdict`` (of REQUESTED_VERDICTS) from outside the compiled loop, between two of its
    calls: ``supervisor`` is the block's state in the run vector. The next tick logs the verdict, ends the leg and
    starts the safe action, as on a breach of the limits. False (nothing changed) when an abort is already under
    way."""
    if verdict not in REQUESTED_VERDICTS.values():
        raise ValueError(f"verdict = {verdict!r}: an abort asked from outside carries one of "
                         f"{sorted(REQUESTED_VERDICTS.values())} ({', '.join(REQUESTED_VERDICTS)})")
    if supervisor[SupervisorState.VERDICT] != SAFE:
        return False
    supervisor[SupervisorState.VERDICT], supervisor[SupervisorState.ABORT_TIME] = verdict, float("nan")
    return True


BLOCK = Block(name="supervisor", description="the [safety] limits: an abort, and when its safe action is over",
              tick=tick, start=start, state=SupervisorState, columns=(Column.SUPERVISOR,))
