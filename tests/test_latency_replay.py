"""The latency replay of late position fixes ([positioning] kind = "fix" with a latency) against a Kalman filter
written for the tests (kalman_replay): the fix and the log's velocities through the water in, the estimate at
every tick out."""

from __future__ import annotations

import tomllib

import numpy as np

from kalman_replay import kalman_replay
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict
from maresim.missions import PAPER_MISSIONS

PERIOD = 0.01  # the shipped gains' control period (s)


def test_a_fix_valid_when_a_late_one_arrives_keeps_it():
    """With a latency of one fix period (2 s at 0.5 Hz), a fix becomes valid on the very tick the one before it
    arrives: the estimate kept for it must include the one that arrived, or it rewinds to an estimate without
    it (with a longer latency the replay of a fix in between covers that tick again). The loop's estimate
    equals the filter written apart at every tick, to a micrometre (measured 3e-12 m). Planted: the tick's
    estimate not kept again after the replay (0.93 m off; the estimate's error RMS after 60 s on seeds 1-3 then
    0.55-0.57 m against 0.36-0.46 m: main's behaviour before this test)."""
    data = tomllib.loads((PAPER_MISSIONS / "line.toml").read_text())
    data.update(seed=3, max_time=200.0)
    data["positioning"] = {"rate_hz": 0.5, "sigma": 1.5, "latency": 2.0}
    run = fly(mission_from_dict(data, source="line.toml", base_dir=PAPER_MISSIONS))
    log = run.log
    status = log.labels("fix_status")
    rows = np.flatnonzero((status == "accepted") | (status == "rejected"))
    latency = int(round(2.0 / PERIOD))
    sigma = 1.5
    estimates, statuses = kalman_replay(log, run.mission.mission.estimator, PERIOD, rows - latency, rows,
                                        np.column_stack([log["fix_x"][rows], log["fix_y"][rows]]),
                                        [(sigma * sigma, 0.0, sigma * sigma)] * len(rows))
    assert len(rows) >= 90
    np.testing.assert_allclose(estimates, np.column_stack([log["x_est"], log["y_est"]]), atol=1e-6)
    assert statuses == list(status[rows])
