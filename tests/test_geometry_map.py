"""The beacons' geometry map (issue 22): the horizontal dilution of precision against closed forms and a
finite-difference Jacobian of the slant ranges, and geometry.png drawing it north up.

Every test names the bug it was seen to catch, planted in a scratch copy of src/ (then reverted).
"""

from __future__ import annotations

import numpy as np
import pytest

from maresim.navigation.dilution import horizontal_dop
from maresim.report.geometry_figure import (
    GEOMETRY_NAME, GRID_CELLS, HDOP_RANGE, MARGIN_FRACTION, MARGIN_MIN, geometry_figure, geometry_grid, geometry_map_figure, map_extent, planned_paths,
    write_geometry_figure,
)
from maresim.sim.legs import LegInfo
from synthetic import tick_log

TRIANGLE = np.array([[0.0, 0.0, 30.0], [300.0, 0.0, 30.0], [150.0, 250.0, 30.0]])  # issue 22's example
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def jacobian_hdop(beacons: np.ndarray, x: float, y: float, depth: float, step: float = 1e-4) -> float:
    """sqrt(trace((J^T J)^-1)) with J the slant ranges' Jacobian in (x, y) by central differences and the
    inverse by numpy: the definition, computed without the closed form."""
    def ranges(px: float, py: float) -> np.ndarray:
        return np.linalg.norm(beacons - np.array([px, py, depth]), axis=1)

    jacobian = np.column_stack([(ranges(x + step, y) - ranges(x - step, y)) / (2 * step),
                                (ranges(x, y + step) - ranges(x, y - step)) / (2 * step)])
    return float(np.sqrt(np.trace(np.linalg.inv(jacobian.T @ jacobian))))


def test_hdop_of_a_square_around_the_vehicle_is_its_closed_form():
    """Four beacons on a square about the vehicle, R = 100 m away horizontally, d below: each gradient's
    horizontal part is R / sqrt(R^2 + d^2) long, H^T H = 2 s^2 I, HDOP = 1 / s (1 at the vehicle's depth).
    Planted: the slant range's vertical part left out of the normalisation (HDOP 1 at every d: failed)."""
    for d in (0.0, 50.0, 200.0):
        beacons = np.array([[100.0, 0.0, 5.0 + d], [-100.0, 0.0, 5.0 + d], [0.0, 100.0, 5.0 + d],
                            [0.0, -100.0, 5.0 + d]])
        s = 100.0 / np.hypot(100.0, d)
        assert horizontal_dop(beacons, 0.0, 0.0, 5.0) == pytest.approx(1.0 / s, rel=1e-12)


def test_hdop_equals_the_ranges_jacobian_everywhere():
    """At random points (and array shapes) the vectorised closed form equals the finite-difference
    definition to 1e-6 (measured 5e-10). Planted: the determinant's cross term added (a c + b^2: failed);
    the trace of H^T H used instead of its inverse's (failed)."""
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-200.0, 500.0, (3, 7)), rng.uniform(-200.0, 450.0, (3, 7))
    hdop = horizontal_dop(TRIANGLE, x, y, 5.0)
    assert hdop.shape == (3, 7)
    expected = np.vectorize(lambda a, b: jacobian_hdop(TRIANGLE, a, b, 5.0))(x, y)
    np.testing.assert_allclose(hdop, expected, rtol=1e-6)


def test_hdop_is_infinite_on_a_two_beacon_baseline_and_grows_towards_it():
    """Two beacons on a slanted baseline: on the line through them (between them and beyond) the gradients
    are parallel and the HDOP infinite; off it it falls as 1 / distance (doubling the distance about
    halves it), and it is infinite everywhere with one beacon or none. Planted: the singular test left
    out (NaN, inf and 1e8 on the line, from round-off: failed); ``>`` the tolerance written ``<`` (finite
    points infinite: failed)."""
    pair = np.array([[0.0, 0.0, 30.0], [300.0, 200.0, 30.0]])
    along = np.array([-0.25, 0.0, 0.1, 1.0 / 3.0, 0.5, 0.9, 1.4])
    on_line = horizontal_dop(pair, 300.0 * along, 200.0 * along, 5.0)
    assert np.all(np.isposinf(on_line))
    normal = np.array([-200.0, 300.0]) / np.hypot(200.0, 300.0)
    offsets = np.array([1.0, 2.0, 4.0])
    near = horizontal_dop(pair, 150.0 + offsets * normal[0], 100.0 + offsets * normal[1], 5.0)
    assert np.all(np.isfinite(near)) and near[0] > near[1] > near[2]
    assert near[0] / near[1] == pytest.approx(2.0, rel=0.01) and near[1] / near[2] == pytest.approx(2.0, rel=0.01)
    assert np.all(np.isinf(horizontal_dop(TRIANGLE[:1], np.array([0.0, 10.0, 100.0]), 50.0, 5.0)))
    assert np.all(np.isinf(horizontal_dop(np.zeros((0, 3)), np.array([0.0, 10.0]), 50.0, 5.0)))


def test_bad_beacons_and_depth_are_refused():
    """Planted: the shape check removed (a (3, 2) array was read as x, y with z missing: failed)."""
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        horizontal_dop(TRIANGLE[:, :2], 0.0, 0.0, 5.0)
    with pytest.raises(ValueError, match="beacon 1"):
        horizontal_dop(np.array([[0.0, 0.0, 1.0], [np.nan, 0.0, 1.0]]), 0.0, 0.0, 5.0)
    with pytest.raises(ValueError, match="depth"):
        horizontal_dop(TRIANGLE, 0.0, 0.0, float("nan"))


def _image(figure):
    axis = figure.axes[0]
    return axis, axis.images[0]


def test_the_map_image_is_the_hdop_north_up():
    """The image's pixel (row i, column j), at the centre the image's own extent gives it, holds the HDOP
    of the Jacobian definition there, clipped to HDOP_RANGE; rows are north (x), columns east (y). Two
    beacons on a north-south line: their baseline is a column of the image at the clip maximum.
    Planted: north and east swapped in the grid (east on the rows: failed); origin="upper" (north down: failed)."""
    pair = np.array([[0.0, 0.0, 30.0], [200.0, 0.0, 30.0]])
    figure = geometry_map_figure(pair, ["A", "B"], depth=5.0, planned=[[(0.0, 60.0), (200.0, 60.0)]])
    axis, image = _image(figure)
    shown = np.asarray(image.get_array())
    west, east, south, north = image.get_extent()
    rows, columns = shown.shape
    assert image.origin == "lower"
    centre_north = south + (north - south) * (np.arange(rows) + 0.5) / rows
    centre_east = west + (east - west) * (np.arange(columns) + 0.5) / columns
    rng = np.random.default_rng(1)
    for i, j in zip(rng.integers(0, rows, 25), rng.integers(0, columns, 25)):
        if abs(centre_east[j]) < 1.0:
            continue  # the baseline: below
        expected = np.clip(jacobian_hdop(pair, centre_north[i], centre_east[j], 5.0), *HDOP_RANGE)
        assert shown[i, j] == pytest.approx(expected, rel=1e-6), (i, j)
    baseline = int(np.argmin(np.abs(centre_east)))
    inside = (centre_north > 0.0) & (centre_north < 200.0)
    assert abs(centre_east[baseline]) < 0.6 * (east - west) / columns
    assert np.all(shown[inside, baseline] == HDOP_RANGE[1])
    assert axis.get_xlabel().startswith("east") and axis.get_ylabel().startswith("north")


def test_the_colour_on_a_baseline_is_the_clip_maximum():
    """Where the HDOP is infinite (a cell centred on a two-beacon baseline) the map has the colour bar's
    top colour, not the 'bad' (blank) one. Planted: inf made NaN before drawing (blank: failed); the colour
    scale's top set to 100 instead of the clip (failed)."""
    pair = np.array([[0.0, 0.0, 30.0], [0.0, 200.0, 30.0]])  # an east-west baseline: a row of the image
    # a path south of the baseline, placed so that the map's south edge (the path less the margin) and its square
    # cells (GRID_CELLS along the east span, the longer) put a row of centres on north = 0
    margin = max(MARGIN_FRACTION * 200.0, MARGIN_MIN)
    cell = (200.0 + 2.0 * margin) / GRID_CELLS
    south_path = margin - (np.ceil(margin / cell) + 0.5) * cell
    figure = geometry_map_figure(pair, ["A", "B"], depth=5.0, planned=[[(south_path, 0.0), (south_path, 200.0)]])
    _, image = _image(figure)
    west, east, south, north = image.get_extent()
    rows, columns = image.get_array().shape
    i = int(np.floor((0.0 - south) / (north - south) * rows))  # the row holding north = 0
    j = int(np.floor((100.0 - west) / (east - west) * columns))  # east = 100, between the beacons
    centre = (south + (north - south) * (i + 0.5) / rows, west + (east - west) * (j + 0.5) / columns)
    assert centre[0] == pytest.approx(0.0, abs=1e-9)
    assert np.isinf(horizontal_dop(pair, *centre, 5.0))
    colour = image.to_rgba(image.get_array())[i, j]
    np.testing.assert_allclose(colour, image.cmap(1.0), atol=1e-9)  # the colour map's top colour
    assert colour[3] == 1.0


def test_geometry_grid_spans_the_beacons_and_paths():
    """The extent holds every beacon and path point with a margin; the grid's cells are square.
    Planted: the paths left out of the extent (the track off the map: failed)."""
    path = np.array([[-400.0, 50.0], [20.0, 700.0]])
    extent = map_extent(TRIANGLE, [path])
    assert extent[0] < -400.0 and extent[1] > 300.0 and extent[2] < 0.0 and extent[3] > 700.0
    north, east, hdop = geometry_grid(TRIANGLE, 5.0, extent)
    assert hdop.shape == (north.size, east.size)
    assert np.diff(north)[0] == pytest.approx(np.diff(east)[0], rel=1e-9)


def test_the_tracks_are_drawn_north_up_and_the_file_is_written(tmp_path):
    """The planned path, true track and estimate are drawn as (east, north); the beacons are labelled by
    name; geometry.png is a PNG. Planted: the track drawn as (x, y) on (horizontal, vertical): failed."""
    track = np.column_stack([np.linspace(10.0, 280.0, 50), np.full(50, 80.0)])
    estimate = track + [0.5, -0.3]
    figure = geometry_map_figure(TRIANGLE, ["A", "B", "C"], depth=5.0, planned=[[(10.0, 80.0), (280.0, 80.0)]],
                                 track=track, estimate=estimate, title="t")
    axis = figure.axes[0]
    lines = {line.get_label(): line for line in axis.get_lines()}
    np.testing.assert_allclose(lines["flown (true) track"].get_xdata(), track[:, 1])
    np.testing.assert_allclose(lines["flown (true) track"].get_ydata(), track[:, 0])
    np.testing.assert_allclose(lines["estimated track"].get_ydata(), estimate[:, 0])
    np.testing.assert_allclose(lines["planned path"].get_xdata(), [80.0, 80.0])
    np.testing.assert_allclose(lines["beacons"].get_xdata(), TRIANGLE[:, 1])
    assert {text.get_text().split()[0] for text in axis.texts} >= {"A", "B", "C"}
    written = write_geometry_figure(figure, tmp_path)
    assert written.name == GEOMETRY_NAME and written.read_bytes().startswith(PNG_SIGNATURE)


def _leg(index: int, mode: str, geometry: dict) -> LegInfo:
    return LegInfo(index=index, name=mode, vertical_mode="depth", horizontal_mode=mode, geometry=geometry, until={},
                   start_time=0.0, end_time=19.0, end_condition_met=True)


def test_geometry_figure_of_a_run_draws_its_legs_plans_and_log():
    """From a log and legs: the line leg's plan (start, end of its geometry) and a circle's ring, the log's
    x, y and x_est, y_est, at the log's median depth. Planted: the estimate drawn from x, y (failed); the
    mean depth instead of the median (5.75 m: failed)."""
    n = 20
    x, y = np.linspace(0.0, 100.0, n), np.full(n, 30.0)
    z = np.where(np.arange(n) < 15, 7.0, 2.0)
    log = tick_log(n, {"t": np.arange(n) * 1.0, "leg": 0.0, "x": x, "y": y, "z": z, "x_est": x + 1.0,
                       "y_est": y - 1.0})
    legs = [_leg(0, "line", {"start": (0.0, 30.0), "end": (100.0, 30.0)}),
            _leg(1, "circle", {"center": (50.0, 60.0), "radius": 10.0, "direction": "ccw"})]
    paths = planned_paths(legs)
    np.testing.assert_allclose(paths[0], [[0.0, 30.0], [100.0, 30.0]])
    np.testing.assert_allclose(np.hypot(paths[1][:, 0] - 50.0, paths[1][:, 1] - 60.0), 10.0)
    figure = geometry_figure(log, legs, beacons=TRIANGLE, names="ABC", title="run")
    lines = {line.get_label(): line for line in figure.axes[0].get_lines()}
    np.testing.assert_allclose(lines["estimated track"].get_ydata(), x + 1.0)
    np.testing.assert_allclose(lines["flown (true) track"].get_xdata(), y)
    image = figure.axes[0].images[0]  # at the median depth of the log, 7 m
    west, east, south, north = image.get_extent()
    rows, columns = image.get_array().shape
    centre = (south + (north - south) * 0.5 / rows, west + (east - west) * 0.5 / columns)
    assert image.get_array()[0, 0] == pytest.approx(np.clip(jacobian_hdop(TRIANGLE, *centre, 7.0), *HDOP_RANGE))
