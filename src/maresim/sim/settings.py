"""The run's settings vector: what the loop's blocks read of the mission and the plant settings
(packed by maresim.flight.loop_inputs.loop_settings)."""

from __future__ import annotations

from ..layout import Fields, Layout
from ..navigation.contract import TUNING_SIZE


class Settings(Fields):
    """The run's settings vector (see maresim.flight.loop_inputs.loop_settings)."""

    STEP = 1
    STEPS = 1
    MAX_TIME = 1
    PITCH_LIMIT = 1
    THRUST_SCALE = 1
    POSITIONING = 1
    ESTIMATOR = 1  # the estimator's code (maresim.navigation.registry)
    TUNING = TUNING_SIZE  # its tuning (maresim.navigation.contract.TUNING)
    LATENCY_TICKS = 1
    MAX_SIGMA = 1
    MAX_DEPTH = 1
    ABORT_ON_FAULT = 1
    SAFE_SURFACE = 1
    VELOCITY_GROUND = 1
    SAFE_DURATION = 1
    INITIAL_ERROR_X = 1
    INITIAL_ERROR_Y = 1
    LOG_MEASURED = 1  # 1: the log has MEASURED_COLUMNS after LOG_COLUMNS (maresim.sim.tables.logs_measured)
    PINGS = 1  # rows of the ping table (the LBL interrogations: maresim.sim.ranging)
    MAX_RANGE = 1  # m: no reply from a beacon farther at the interrogation
    ASSUMED_SOUND_SPEED = 1  # m/s: the speed the vehicle turns a round trip into a range with
    RANGE_SIGMA = 1  # m: a range's error (1 sigma), as the estimator weighs it (LBL) or the transceiver (USBL)
    USBL_PINGS = 1  # rows of the USBL ping table (maresim.sim.usbl)
    TRANSCEIVER = 5  # the USBL transceiver: x, y, z at t = 0, velocity north, east (maresim.sensing.usbl)
    TURNAROUND = 1  # s: the vehicle's transponder's, from an interrogation to its reply
    BEARING_SIGMA = 1  # rad: the USBL bearing's error (1 sigma)
    ELEVATION_SIGMA = 1  # rad: the USBL elevation's error
    FIX_DELAY = 1  # s: from the reply's reception at the transceiver to the fix's at the vehicle
    WAVES = 1  # 1: the mission has [waves]: the log has WAVE_COLUMNS after MEASURED_COLUMNS (maresim.sim.tables)


SETTINGS = Layout.of("settings", Settings)
SETTINGS_SIZE = SETTINGS.size
