"""The position estimators a mission may choose (``[estimator] kind``), one line each; an estimator's code is
its position here, and the first is the default.

Every entry is an :class:`~maresim.navigation.contract.Estimator` declared in its own module. To add one, write
its module and add it below; the mission schema, the run vector's sizes and the loop's dispatch follow.
"""

from __future__ import annotations

from ..compiled import generated_switch
from . import alpha_beta, dead_reckoning, kalman, range_ekf
from .contract import KERNELS

ESTIMATORS = (
    kalman.ESTIMATOR,
    dead_reckoning.ESTIMATOR,
    range_ekf.ESTIMATOR,
    alpha_beta.ESTIMATOR,
)

#: {name: code}, unique names checked; the names in code order.
ESTIMATOR_CODES = {estimator.name: code for code, estimator in enumerate(ESTIMATORS)}
if len(ESTIMATOR_CODES) != len(ESTIMATORS):
    raise ValueError(f"an estimator name is registered twice: {[estimator.name for estimator in ESTIMATORS]}")
ESTIMATOR_NAMES = tuple(ESTIMATOR_CODES)
DEFAULT_ESTIMATOR = ESTIMATOR_NAMES[0]
#: The default with the ranges of LBL: the first estimator that takes them.
DEFAULT_RANGE_ESTIMATOR = next(estimator.name for estimator in ESTIMATORS if "ranges" in estimator.takes)
#: {name: the measurements it takes} (maresim.navigation.contract.MEASUREMENT_KINDS).
TAKES = {estimator.name: estimator.takes for estimator in ESTIMATORS}
#: The slots the run vector keeps for an estimator's state and covariance (the largest estimator's).
STATE_CAPACITY = max(estimator.state_size for estimator in ESTIMATORS)
COVARIANCE_CAPACITY = max(estimator.covariance_size for estimator in ESTIMATORS) ** 2
#: By code: each estimator's state size and covariance size (read by the loop to shape its views).
STATE_SIZES = tuple(estimator.state_size for estimator in ESTIMATORS)
COVARIANCE_SIZES = tuple(estimator.covariance_size for estimator in ESTIMATORS)


#: ``estimator_<kernel>(code, *arguments)``: the kernel of estimator ``code`` (maresim.navigation.contract),
#: inlined into the loop (most are called on every tick, and are a few operations each).
(estimator_initialise, estimator_predict, estimator_correct, estimator_correct_current, estimator_reset,
 estimator_correct_range, estimator_reopen, estimator_position, estimator_current, estimator_position_variance) = (
    generated_switch(f"estimator_{kernel}", tuple(getattr(estimator, kernel) for estimator in ESTIMATORS),
                     arguments, inline=True)
    for kernel, arguments in KERNELS.items())
