"""The attitude memo (maresim.model.kinematics.cos_sin) the estimate, the controllers and the plant share within a
tick: whatever it keeps, it answers what numpy's cos and sin answer for the angle asked, bit for bit."""

from __future__ import annotations

import numpy as np

from maresim.model.kinematics import ATTITUDE_MEMO_SIZE, PITCH_SLOT, ROLL_SLOT, YAW_SLOT, clear_attitude_memo, cos_sin


def _bits(value: float) -> int:
    return int(np.float64(value).view(np.int64))


def test_every_answer_is_numpys_cos_and_sin_of_the_angle_asked_whatever_was_kept():
    """Angles asked over and over in the three slots, repeated (hits) and changed (misses), -0.0 right after 0.0
    and the other way round, and NaN: each answer has the bits of np.cos and np.sin of that angle. Planted bugs it
    catches: the sign of zero not compared (sin(-0.0) answered +0.0 after 0.0); a slot's memo at ``slot`` instead of
    ``3 * slot`` (the roll's cosine answered for the pitch); a kept value returned without comparing the angle."""
    memo = np.empty(ATTITUDE_MEMO_SIZE)
    clear_attitude_memo(memo)
    assert np.isnan(memo).all()
    rng = np.random.default_rng(3)
    angles = [0.0, 0.0, -0.0, -0.0, 0.0, np.pi, np.pi, -np.pi, 1e-300, np.nan, np.nan, 0.3, 0.3]
    angles += list(rng.uniform(-np.pi, np.pi, 20).repeat(2))
    for angle in angles:
        for slot, offset in ((ROLL_SLOT, 0.0), (PITCH_SLOT, 0.1), (YAW_SLOT, -0.2)):
            asked = angle + offset if offset and angle == angle and angle != 0.0 else angle
            c, s = cos_sin(memo, slot, asked)
            assert (_bits(c), _bits(s)) == (_bits(np.cos(asked)), _bits(np.sin(asked))), (slot, asked)
