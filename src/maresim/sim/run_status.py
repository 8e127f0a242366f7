"""How a run stands: going, or how it ended (the loop's Loop.STATUS; the integrator's failure codes too)."""

from __future__ import annotations

from .integrator import RUNNING

#: The run has not ended yet.
RUN_GOING = RUNNING
#: Why a run stopped, besides the integrator's codes: every leg ended by its condition, max_time came, the
#: supervisor aborted it (and its safe action ended).
COMPLETED, TIME_LIMIT, ABORTED = 10, 11, 12
