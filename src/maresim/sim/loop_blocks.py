"""The blocks of a control tick, in the order they run: one line each (maresim.sim.block).

The run vector, the start of a run and the compiled loop of maresim.sim.closed_loop are written from this list:
to add a block, write its module (its state, kernels and log columns) and add it below, where in the tick it
belongs. A kernel reads what the blocks before it in the tick wrote (the navigation state after the instruments
and the estimation, the commands after the controllers).
"""

from __future__ import annotations

from . import estimation
from . import instruments as sensing
from . import controllers, environment, leg_sequence, plant_block, ranging, supervisor, thrusters, usbl

BLOCKS = (
    environment.BLOCK,  # the current at t, the thruster faults due
    sensing.INSTRUMENTS,  # depth, attitude, rates as read
    ranging.BLOCK,  # LBL interrogations and replies; the ranges into the estimate
    usbl.BLOCK,  # USBL interrogations, replies and the transceiver's fixes
    estimation.ESTIMATION,  # the position fixes into the estimate
    usbl.FIXES,  # the USBL fixes into the estimate
    estimation.NAVIGATION,  # velocity samples: the position, velocity and current read
    sensing.MEASURED,  # what the controllers read, logged
    supervisor.BLOCK,  # the [safety] limits
    leg_sequence.BLOCK,  # the legs' end conditions, the next leg; the run's end
    controllers.BLOCK,  # the leg's modes and the velocity controllers (or the safe action)
    thrusters.BLOCK,  # allocation; thrusts commanded and delivered
    plant_block.BLOCK,  # the true state logged; the time limit; the plant one control period on
    estimation.PREDICTION,  # the estimator's process model
)
