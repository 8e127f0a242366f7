"""A command latency over IMC degrades a client's depth step by what it costs in process: benchmarks/sil_figures.py's
client (a PID on depth to the fore and aft thrusts, in a process of its own) lock-stepped over IMC with the link's
--latency 0.1 s flies the true depth of the same controller on an in-process Link with latency 0.1 s (IMC's fp32
states aside), which differs from the flight without latency by the latency's own effect."""

from __future__ import annotations

import os
import sys

import numpy as np

BENCHMARKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
sys.path.insert(0, BENCHMARKS)
import sil_figures  # noqa: E402


def test_a_latency_over_imc_costs_what_it_costs_in_process():
    """Measured: the latency moves the depth by 56 mm at most over 10 s; the IMC flight is within 1e-8 m of the
    in-process one with the same latency. Planted bug it caught: the serve's --latency not given to its link (the
    IMC flight is the one without latency, 56 mm off)."""
    seconds = 10.0
    ticks = int(round(seconds / 0.01)) + 1
    without = np.asarray(sil_figures.in_process(sil_figures.mission(seconds)).result().log["z"])
    delayed = np.asarray(sil_figures.in_process(sil_figures.mission(seconds), latency=0.1).result().log["z"])
    server = sil_figures.served(sil_figures.mission(seconds), ticks, latency=0.1)  # its client in another process
    over_imc = np.asarray(server.result().log["z"])
    assert len(over_imc) == len(delayed) == len(without)
    effect = np.max(np.abs(delayed - without))
    assert effect > 2e-3, effect
    assert np.max(np.abs(over_imc - delayed)) < 0.1 * effect
