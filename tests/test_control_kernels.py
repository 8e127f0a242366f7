"""Kernels of the control layer on their own: allocation under saturation, anti-windup, switching."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.control.allocation import allocate_pair
from maresim.control.vertical_position import pi_with_anti_windup
from maresim.guidance import APPROACH, PROXIMITY
from maresim.guidance.switching import bounded_integral, next_phase
from maresim.mission.loading import mission_from_dict
from maresim.flight.mission_run import fly


def test_allocation_keeps_the_differential_and_gives_up_the_common_mode():
    a, b = allocate_pair(30.0, 10.0, 21.5)  # asks for common 20, differential 10
    assert (a, b) == (21.5, 1.5)  # plain clipping would give (21.5, 10): the yaw moment halved
    assert a - b == pytest.approx(20.0)


def test_allocation_clips_a_differential_beyond_the_limit_and_leaves_no_common_mode():
    assert allocate_pair(40.0, -35.0, 21.5) == (21.5, -21.5)


def test_allocation_leaves_feasible_commands_alone():
    assert allocate_pair(12.0, -3.0, 21.5) == (12.0, -3.0)


def test_anti_windup_holds_the_integral_at_zero_outside_the_saturation():
    output, integral = pi_with_anti_windup(2.0, 5.0, 1.0, 0.1, 0.5, 0.01)
    assert integral == 0.0 and output == -0.5  # error clipped to e_max, integral reset (eq. 38)
    output, integral = pi_with_anti_windup(0.2, 0.0, 1.0, 0.1, 0.5, 0.01)
    assert integral == pytest.approx(0.002) and output == pytest.approx(-0.2 - 0.0002)


def test_switching_has_hysteresis():
    assert next_phase(APPROACH, 6.0, 5.0, 8.0) == APPROACH
    assert next_phase(APPROACH, 4.9, 5.0, 8.0) == PROXIMITY
    assert next_phase(PROXIMITY, 7.9, 5.0, 8.0) == PROXIMITY
    assert next_phase(PROXIMITY, -8.1, 5.0, 8.0) == APPROACH


def test_bounded_integral_limits_the_contribution():
    assert bounded_integral(0.0, 100.0, 1.0, 0.01, 0.3) == pytest.approx(30.0)  # 0.01 * 30 = 0.3


@pytest.mark.parametrize("start_deg, target_deg, expected_sign", [(0.0, 90.0, 1.0), (170.0, -170.0, 1.0),
                                                                  (-170.0, 170.0, -1.0)])
def test_heading_hold_turns_the_short_way_and_holds(start_deg, target_deg, expected_sign):
    data = dict(name="heading", vehicle="mares", seed=1, max_time=60.0,
                start=dict(position=[0.0, 0.0, 5.0], attitude_deg=[0.0, 0.0, start_deg]),
                legs=[dict(name="turn", vertical=dict(mode="depth", depth=5.0),
                           horizontal=dict(mode="heading", heading_deg=target_deg, u=0.5))])
    log = fly(mission_from_dict(data, source="heading", base_dir=None)).log
    first_turn = log["r"][1:200]
    assert np.sign(first_turn[np.abs(first_turn) > 1e-3][0]) == expected_sign
    error = np.degrees(np.angle(np.exp(1j * (log["psi"] - np.radians(target_deg)))))
    assert np.abs(error[log.t >= 40.0]).max() <= 0.5


def test_depth_loop_gives_way_to_a_large_pitch_error():
    from maresim.control.gains import Gain, load_gains, pack_controller
    from maresim.control.vertical_position import depth_reference
    from maresim.model.vehicle_file import gains_path_for, load_vehicle, resolve_vehicle_path

    ctrl = pack_controller(load_vehicle("mares"), load_gains(gains_path_for(resolve_vehicle_path("mares"))))
    assert ctrl[Gain.PT_PRIORITY_ERROR] == pytest.approx(np.radians(30.0))
    w_ref, integral = depth_reference(5.0, 10.0, np.radians(45.0), 0.0, 0.2, 0.01, ctrl)
    assert w_ref == 0.0 and integral == 0.2  # no heave demand, integral held
    w_ref, _ = depth_reference(5.0, 10.0, np.radians(20.0), 0.0, 0.0, 0.01, ctrl)
    assert w_ref == pytest.approx(0.5)  # within the priority error: eq. (36), clipped to max_w_ref
