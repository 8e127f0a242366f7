"""The compiled kernels of identify's equation error (:mod:`.equation_error`): the local fit that smooths and
differentiates a channel on its own samples, and the force terms of eq. (4) at each sample.

Kept apart from :mod:`.equation_error` so that they import only the model's kernels: the compiled cache's stamp
follows every module compiled code imports (:func:`maresim.compiled.compiled_sources`), and the equation
error's own imports (the vehicle file, the trials) would bring the mission loader into it.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel
from ..model.dynamics import coriolis_vector, damping_vector, restoring_vector


@kernel
def local_fit(t, y, grid, half_width, out):
    """At each grid time g, from the samples within ``half_width`` h of it (``t`` sorted): out[k] = (the mean of
    y weighted by the parabola h^2 - (t - g)^2, the least-squares slope of a straight line through them, samples
    before g, samples after g); NaN where fewer than three samples are in reach. For samples dense in time the
    slope is the derivative of y averaged with the same parabola as the mean is (integrate sum (t - g) y by
    parts), so that the two sides of an equation error are smoothed alike."""
    n = t.shape[0]
    first = 0
    for k in range(grid.shape[0]):
        g = grid[k]
        while first < n and t[first] < g - half_width:
            first += 1
        count = weights = weighted = s1 = s2 = m0 = m1 = 0.0
        before = 0
        after = 0
        i = first
        while i < n and t[i] <= g + half_width:
            tau = t[i] - g
            weight = half_width * half_width - tau * tau
            count += 1.0
            weights += weight
            weighted += weight * y[i]
            s1 += tau
            s2 += tau * tau
            m0 += y[i]
            m1 += y[i] * tau
            if tau < 0.0:
                before += 1
            elif tau > 0.0:
                after += 1
            i += 1
        out[k, 2] = before
        out[k, 3] = after
        spread = s2 - s1 * s1 / max(count, 1.0)
        if count < 3.0 or weights <= 0.0 or spread <= 1e-12 * half_width * half_width * count:
            out[k, 0] = np.nan
            out[k, 1] = np.nan
            continue
        out[k, 0] = weighted / weights
        out[k, 1] = (m1 - s1 * m0 / count) / spread


@kernel
def force_terms(nu, depth, phi, theta, params, out):
    """out[i] = C(nu_i) nu_i + D(nu_i) nu_i + g(eta_i) of eq. (4) at each sample i (the packed vehicle
    ``params``)."""
    work = np.zeros((3, 6))
    for i in range(nu.shape[0]):
        coriolis_vector(nu[i], params, work[0])
        damping_vector(nu[i], params, work[1])
        restoring_vector(depth[i], np.cos(phi[i]), np.sin(phi[i]), np.cos(theta[i]), np.sin(theta[i]), params,
                         work[2])
        for j in range(6):
            out[i, j] = work[0, j] + work[1, j] + work[2, j]
