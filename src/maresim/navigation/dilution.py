"""The horizontal dilution of precision (HDOP) of slant ranges to seabed beacons (LBL), over a map.

A vehicle at (x, y) and a known depth measures its slant range r_i = |p - b_i| to each beacon b_i. The
range's gradient in the horizontal position is the horizontal part of the unit vector from the beacon to
the vehicle, h_i = ((x - b_x) / r_i, (y - b_y) / r_i); H stacks the h_i as rows. With independent ranges of
equal standard deviation sigma_r, the least-squares position has the covariance sigma_r^2 (H^T H)^-1, so

    HDOP = sqrt(trace((H^T H)^-1))

is how many times sigma_r the horizontal position error is (its RMS, north and east together): HDOP 1.5
with 0.3 m ranges is 0.45 m of position. It is about 2 / sqrt(n) at best with n beacons around the vehicle
in the horizontal plane, grows as the vehicle nears the line through two beacons (the two gradients
become parallel) and is infinite on it, and with fewer than two beacons. A beacon deep below the vehicle
gives little horizontal information: its h_i is short (the depth is known, not estimated).

Plain numpy, vectorised over the map (the 2 x 2 inverse in closed form).
"""

from __future__ import annotations

import numpy as np

#: H^T H counts as singular when its determinant is below this fraction of its trace squared (a pair of
#: gradients parallel to within about 1e-6 rad): there, the HDOP is infinite.
SINGULAR_FRACTION = 1e-12


def checked_beacons(beacons) -> np.ndarray:
    """``beacons`` as an (n, 3) float array of finite x, y, z (NED, m); ValueError naming the problem."""
    array = np.asarray(beacons, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"beacons must be an (n, 3) array of x, y, z positions (m); got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if bad.size:
        raise ValueError(f"beacon {int(bad[0])} has position {array[bad[0]].tolist()}: every coordinate must be "
                         "finite")
    return array


def horizontal_dop(beacons, x, y, depth: float) -> np.ndarray:
    """The HDOP of slant ranges from ``beacons`` at horizontal positions (``x`` north, ``y`` east; arrays of
    one shape, or broadcasting to one) and the vehicle's ``depth`` (z, m, positive down): an array of that
    shape, ``inf`` where H^T H is singular (on the line through two beacons when they are the only ones
    that see the vehicle; everywhere with fewer than two beacons).

    ``beacons``: an (n, 3) array of positions (x, y, z NED, m). A beacon at the vehicle's own position (a
    slant range of zero) adds no gradient.
    """
    beacons = checked_beacons(beacons)
    depth = float(depth)
    if not np.isfinite(depth):
        raise ValueError(f"depth = {depth!r}: must be finite (m, positive down)")
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    a = np.zeros(x.shape)  # sum of h_x^2
    b = np.zeros(x.shape)  # sum of h_x h_y
    c = np.zeros(x.shape)  # sum of h_y^2
    for bx, by, bz in beacons:
        dx, dy = x - bx, y - by
        square = dx * dx + dy * dy + (depth - bz) ** 2
        inverse = np.divide(1.0, square, out=np.zeros(x.shape), where=square > 0.0)  # 1 / r^2
        a += dx * dx * inverse
        b += dx * dy * inverse
        c += dy * dy * inverse
    trace = a + c
    determinant = a * c - b * b
    singular = ~(determinant > SINGULAR_FRACTION * trace * trace) | ~np.isfinite(determinant)
    hdop = np.full(x.shape, np.inf)
    regular = ~singular
    hdop[regular] = np.sqrt(trace[regular] / determinant[regular])  # trace of the inverse: (a + c) / det
    return hdop
