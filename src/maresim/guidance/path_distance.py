"""The signed distance of positions to a path of segments (its nearest segment), in about O(rows log segments).

The distance of a position p to the segment k = p_k -> p_(k+1) is that to its nearest point (the projection
clipped to the segment); the path's is the smallest over its segments, the first segment among equals, signed
by the side of that segment's line (positive to its right, x north, y east). Searching every segment for every
position costs rows x segments (a 10,000-point path and a long log: hours). Here the segments, sorted along a
Hilbert curve through their midpoints so that neighbours in the order are neighbours in the plane, are grouped
FAN_OUT at a time, and the groups again, into a tree of bounding boxes. For each position a descent to the
nearest box at each level gives one segment's distance d; only the boxes within d (a box's distance is a lower
bound of its segments'; the farthest corner of a box kept lowers d on the way) are searched. A segment's
distance is the same floating-point expression as the exhaustive search's, so the result is that search's,
bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

#: Segments (and groups) per box of the tree.
FAN_OUT = 8
#: A box is searched when its distance is within the bound times (1 + this) plus this (m): a margin over the
#: rounding of the distances (about 1e-16 of the coordinates), so that no segment as near as the one found,
#: nor an equally near one, is left out.
MARGIN = 1e-9
#: Positions searched at a time (bounds the memory of the search's pairs).
CHUNK = 4096
#: Every this many positions, one is searched from the tree alone; the others start from their segments.
SAMPLE = 16
#: Bits per axis of the Hilbert curve's grid of the segments' midpoints.
ORDER_BITS = 16


def hilbert_order(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The order of the points (x, y) along a Hilbert curve over their bounding box (stable): consecutive
    points in it are near each other, and so are the points of any run of them."""
    side = 1 << ORDER_BITS
    cells = []
    for values in (x, y):
        low, span = float(np.min(values)), float(np.ptp(values))
        cells.append(np.zeros(values.size, dtype=np.int64) if span == 0.0 else
                     np.minimum(((values - low) / span * side).astype(np.int64), side - 1))
    u, v = cells
    index = np.zeros(u.size, dtype=np.int64)
    half = side // 2
    while half:  # from the largest quadrant down: which quadrant, then turn the frame as the curve does there
        right, up = (u & half) > 0, (v & half) > 0
        index += half * half * ((3 * right) ^ up)
        mirror = right & ~up
        u, v = np.where(mirror, side - 1 - u, u), np.where(mirror, side - 1 - v, v)
        u, v = np.where(up, u, v), np.where(up, v, u)
        half //= 2
    return np.argsort(index, kind="stable")


class PathDistance:
    """The segments of the path through ``points`` (n x 2, n >= 2, finite, no two consecutive equal) and the
    tree of their bounding boxes."""

    def __init__(self, points) -> None:
        points = np.asarray(points, dtype=float)
        start, end = points[:-1], points[1:]
        self.count = len(start)
        lengths = [math.hypot(x2 - x1, y2 - y1) for (x1, y1), (x2, y2) in zip(start, end)]
        self.x1, self.y1 = start[:, 0].copy(), start[:, 1].copy()
        self.length = np.array(lengths)
        self.median_length = float(np.median(self.length))
        self.cx, self.cy = (end[:, 0] - start[:, 0]) / self.length, (end[:, 1] - start[:, 1]) / self.length
        # the tree's leaves are the segments in the curve's order: leaf i is segment self.segment[i]
        self.segment = hilbert_order(0.5 * (start[:, 0] + end[:, 0]), 0.5 * (start[:, 1] + end[:, 1]))
        start, end = start[self.segment], end[self.segment]
        # the boxes, level by level from the leaves up; each level padded to whole groups of FAN_OUT with
        # empty boxes (min +inf, max -inf: infinitely far from every position)
        box = (np.minimum(start[:, 0], end[:, 0]), np.maximum(start[:, 0], end[:, 0]),
               np.minimum(start[:, 1], end[:, 1]), np.maximum(start[:, 1], end[:, 1]))
        self.levels: list[tuple[np.ndarray, ...]] = []
        while True:
            padding = -len(box[0]) % FAN_OUT
            box = tuple(np.concatenate((side, np.full(padding, math.inf if k % 2 == 0 else -math.inf)))
                        for k, side in enumerate(box))
            self.levels.append(box)
            if len(box[0]) == FAN_OUT:
                break
            groups = [side.reshape(-1, FAN_OUT) for side in box]
            box = (groups[0].min(axis=1), groups[1].max(axis=1), groups[2].min(axis=1), groups[3].max(axis=1))
        self.segment = np.concatenate((self.segment, np.zeros(-self.count % FAN_OUT, dtype=self.segment.dtype)))

    def _box_distance(self, level: int, nodes: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of (x, y) to the boxes ``nodes`` of ``level`` (0 inside one; inf to an empty one)."""
        x_min, x_max, y_min, y_max = (side[nodes] for side in self.levels[level])
        dx = np.maximum(np.maximum(x_min - x, x - x_max), 0.0)
        dy = np.maximum(np.maximum(y_min - y, y - y_max), 0.0)
        return np.hypot(dx, dy)

    def _box_reach(self, level: int, nodes: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of (x, y) to the farthest corner of the boxes ``nodes`` of ``level``: no segment in a
        box is farther (inf for an empty box)."""
        x_min, x_max, y_min, y_max = (side[nodes] for side in self.levels[level])
        return np.hypot(np.maximum(x - x_min, x_max - x), np.maximum(y - y_min, y_max - y))

    def _segment_distance(self, segments: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The distance of (x, y) to each of ``segments``, and the side of its line (+1 right, -1 left): the
        expressions of the exhaustive search."""
        x1, y1, cx, cy = self.x1[segments], self.y1[segments], self.cx[segments], self.cy[segments]
        along = np.clip((x - x1) * cx + (y - y1) * cy, 0.0, self.length[segments])
        distance = np.hypot(x - (x1 + along * cx), y - (y1 + along * cy))
        side = np.where(-(x - x1) * cy + (y - y1) * cx >= 0.0, 1.0, -1.0)
        return distance, side

    def signed(self, x, y) -> np.ndarray:
        """The signed distance of each position (x, y) to the path; NaN where x or y is not finite (no
        segment's distance is then finite)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        signed = np.full(x.shape, np.nan)
        finite = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        flat_x, flat_y, flat = x.ravel(), y.ravel(), signed.reshape(-1)
        for begin in range(0, finite.size, CHUNK):
            rows = finite[begin:begin + CHUNK]
            flat[rows] = self._signed_chunk(flat_x[rows], flat_y[rows])
        return signed

    def _signed_chunk(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """signed() of finite positions. A track moves little from one position to the next: the segments
        nearest every SAMPLE-th position (and their neighbours along the path) bound the distance of the
        positions between them, the bound of the search."""
        sampled = np.unique(np.append(np.arange(0, x.size, SAMPLE), x.size - 1))
        nearest, _ = self._search(x[sampled], y[sampled], self._descent_bound(x[sampled], y[sampled]))
        around = np.searchsorted(sampled, np.arange(x.size))  # the sample at or after each position
        guesses = np.stack([nearest[np.maximum(around - 1, 0)], nearest[around]], axis=1)
        guesses = np.clip(np.concatenate([guesses - 1, guesses, guesses + 1], axis=1), 0, self.count - 1)
        distance, _ = self._segment_distance(guesses, x[:, None], y[:, None])
        bound = np.min(distance, axis=1)
        far = np.flatnonzero(bound > self.median_length)  # the guesses missed (positions far apart or from the path)
        bound[far] = np.minimum(bound[far], self._descent_bound(x[far], y[far]))
        return self._search(x, y, bound)[1]

    def _descent_bound(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance of each position to one segment: the one reached by the nearest box at each level."""
        children = np.arange(FAN_OUT)
        top = len(self.levels) - 1
        node = np.zeros(x.size, dtype=np.intp)
        for level in range(top, -1, -1):
            candidates = node[:, None] * FAN_OUT + children if level < top else np.broadcast_to(children, (x.size, FAN_OUT))
            nearest = np.argmin(self._box_distance(level, candidates, x[:, None], y[:, None]), axis=1)
            node = candidates[np.arange(x.size), nearest]
        return self._segment_distance(self.segment[node], x, y)[0]

    def _search(self, x: np.ndarray, y: np.ndarray, bound: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest segment of each position (finite) and its signed distance, searched in the boxes within
        ``bound`` (the distance of some segment): (position, box) pairs, level by level, sorted by position,
        the bound lowered on the way by the nearest farthest corner of the boxes kept."""
        children = np.arange(FAN_OUT)
        top = len(self.levels) - 1
        limit = bound * (1.0 + MARGIN) + MARGIN
        rows, nodes = np.arange(x.size), np.zeros(x.size, dtype=np.intp)
        for level in range(top, -1, -1):
            nodes = (nodes[:, None] * FAN_OUT + children).ravel() if level < top else np.tile(children, x.size)
            rows = np.repeat(rows, FAN_OUT)
            px, py = x[rows], y[rows]
            lower = self._box_distance(level, nodes, px, py)
            near = lower <= limit[rows]
            rows, nodes, px, py, lower = rows[near], nodes[near], px[near], py[near], lower[near]
            if level and rows.size:
                starts = np.flatnonzero(np.diff(rows, prepend=-1))
                reach = np.minimum.reduceat(self._box_reach(level, nodes, px, py), starts) * (1.0 + MARGIN) + MARGIN
                limit[rows[starts]] = np.minimum(limit[rows[starts]], reach)
                near = lower <= limit[rows]
                rows, nodes = rows[near], nodes[near]
        segments = self.segment[nodes]
        distance, side = self._segment_distance(segments, x[rows], y[rows])
        # per position the smallest distance, the first segment among equal ones
        order = np.lexsort((segments, distance, rows))
        rows, segments, distance, side = rows[order], segments[order], distance[order], side[order]
        first = np.flatnonzero(np.diff(rows, prepend=-1))
        nearest, signed = np.zeros(x.size, dtype=np.intp), np.full(x.size, np.nan)
        nearest[rows[first]], signed[rows[first]] = segments[first], side[first] * distance[first]
        return nearest, signed
