"""The mission figures: every file written and a PNG, the plan view drawing each leg's geometry."""

from __future__ import annotations

import warnings

import matplotlib.image
import numpy as np
import pytest
from matplotlib.patches import Circle, FancyArrowPatch

from maresim.sim.legs import GUIDANCE_PHASES, HORIZONTAL_MODES, VERTICAL_MODES, LegInfo
from maresim.report.mission_figures import (FIGURE_NAMES, LYAPUNOV_DECADES, LYAPUNOV_RUNS, PATH_ERROR_FLOOR,
                                            depth_pitch_figure, envelope, estimate_figure, figure_names, leg_color,
                                            lyapunov_figure, path_error_figure, plan_figure, thrusts_figure,
                                            write_mission_figures)
from maresim.sim.log import TickLog
from synthetic import NAN_UNLESS_SET, tick_log

import plan_from_toml

THRUSTERS = ("port", "starboard", "fore", "aft")
MAX_FORCE = np.full(4, 21.5)
CURRENT = (0.2, 0.3, 0.0)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DT = 0.5


def _log(columns: dict[str, np.ndarray], n: int) -> TickLog:
    return tick_log(n, columns)


LEG_PLAN = (  # name, vertical, horizontal, geometry, duration (s)
    ("dive", "heave", "velocity", {}, 20.0),
    ("line", "depth", "line", {"start": (0.0, 50.0), "end": (200.0, 50.0)}, 120.0),
    ("circle", "depth", "circle", {"center": (225.0, 50.0), "radius": 5.0, "direction": "cw"}, 120.0),
    ("hold", "pitch", "goto", {"target": (250.0, 80.0), "tolerance": 2.0}, 100.0),
    ("home", "depth", "heading", {}, 40.0),
    ("surface", "velocity", "velocity", {}, 20.0),
)


def tour() -> tuple[TickLog, list[LegInfo]]:
    """A made-up tour of every horizontal mode: plausible shapes, no physics."""
    legs, pieces, start = [], [], 0.0
    for index, (name, vertical, horizontal, geometry, duration) in enumerate(LEG_PLAN):
        t = start + DT * np.arange(int(duration / DT))
        s = (t - start) / duration
        piece = {"t": t, "leg": np.full(t.size, float(index)),
                 "horizontal_mode": np.full(t.size, float(HORIZONTAL_MODES.index(horizontal))),
                 "vertical_mode": np.full(t.size, float(VERTICAL_MODES.index(vertical)))}
        if horizontal == "line":
            piece.update(x=200.0 * s, y=50.0 + 10.0 * np.exp(-8.0 * s), cross_track=10.0 * np.exp(-8.0 * s),
                         guidance_phase=np.where(s < 0.3, 1.0, 2.0), u_ref=0.5)
        elif horizontal == "circle":
            angle = -2.0 * np.pi * 2.0 * s
            piece.update(x=225.0 + 5.5 * np.sin(angle), y=50.0 + 5.5 * np.cos(angle), cross_track=0.5,
                         guidance_phase=2.0, r_ref=-0.1)
        elif horizontal == "goto":
            approach = np.minimum(s / 0.4, 1.0)
            piece.update(x=230.0 + 20.0 * approach + 0.3 * np.sin(t), y=55.0 + 25.0 * approach,
                         cross_track=np.hypot(20.0, 25.0) * (1 - approach), guidance_phase=np.where(s < 0.4, 1.0, 2.0))
        elif horizontal == "heading":
            piece.update(x=250.0 - 100.0 * s, y=80.0 - 80.0 * s, psi_ref=-2.4)
        else:
            piece.update(x=np.zeros(t.size) if index == 0 else np.full(t.size, 150.0),
                         y=np.zeros(t.size) if index == 0 else np.zeros(t.size), u_ref=0.0, r_ref=0.0)
        if vertical == "heave":
            piece.update(z=1.5 * s, w_ref=0.5, theta_ref=0.0)
        elif vertical == "depth":
            piece.update(z=5.0 - 3.5 * np.exp(-t + start), z_ref=5.0, theta_ref=0.0, theta=0.01 * np.sin(t))
        elif vertical == "pitch":
            piece.update(z=5.0, theta_ref=np.radians(10.0), theta=np.radians(10.0) * (1 - np.exp(-(t - start))))
        else:
            piece.update(z=5.0 * (1 - s), w_ref=-0.25, q_ref=0.0)
        piece.update(u=0.5 + 0.01 * np.sin(t), w=0.1 * np.cos(t), q=0.01 * np.sin(t), r=0.02 * np.cos(t),
                     V_vertical=np.where(s < 0.5, np.exp(-t + start), 0.0),  # exactly zero later: log axis test
                     V_horizontal=np.where(s > 0.9, np.nan, 0.1 * np.exp(-(t - start) / 10.0)))
        for k, thruster in enumerate(THRUSTERS):
            commanded = 25.0 * np.sin(0.05 * t + k)  # beyond the 21.5 N limit at times
            piece[f"f_{thruster}_cmd"] = commanded
            piece[f"f_{thruster}"] = np.clip(commanded, -21.5, 21.5)
        pieces.append(piece)
        legs.append(LegInfo(index=index, name=name, vertical_mode=vertical, horizontal_mode=horizontal,
                            geometry=geometry, until={"time": duration}, start_time=float(t[0]),
                            end_time=float(t[-1]), end_condition_met=True))
        start += duration
    n = sum(piece["t"].size for piece in pieces)
    names = {name for piece in pieces for name in piece}
    columns = {name: np.concatenate([np.broadcast_to(piece.get(name, np.nan if name in NAN_UNLESS_SET else 0.0),
                                                     piece["t"].shape) for piece in pieces]) for name in names}
    return _log(columns, n), legs


@pytest.fixture(scope="module")
def mission():
    return tour()


def test_every_figure_is_written_as_a_png(mission, tmp_path):
    log, legs = mission
    out = tmp_path / "run" / "figures"  # created if missing
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no log-axis or layout warnings either
        paths = write_mission_figures(log, legs, current=CURRENT, max_force=MAX_FORCE, title="tour", out_dir=out)
    assert [path.name for path in paths] == list(figure_names(log))
    assert [path.name for path in paths] == ["plan.png", "depth_pitch.png", "speeds.png", "thrusts.png",
                                             "lyapunov.png", "path_error.png"]  # no estimate: no estimate.png
    assert FIGURE_NAMES == (*figure_names(log), "estimate.png")
    for path in paths:
        assert path.parent == out and path.is_file()
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        height, width = matplotlib.image.imread(path).shape[:2]
        assert width >= 800 and height >= 500


def test_a_figure_is_drawn_the_same_with_collection_paused_and_collection_is_left_as_found(mission):
    """render_mission_figure pauses automatic garbage collection while it draws (a saving of CPU only): the PNG
    is the one savefig writes of the same figure drawn with collection on, and collection is on after it when
    it was on before, off when it was off. Planted: the pause's finally left out (collection stays off after
    a figure: the first check fails); collection turned on unconditionally (a caller's gc.disable undone: the
    second fails)."""
    import gc
    import io

    from maresim.report.mission_figures import DPI, PNG_COMPRESSION, mission_figure, render_mission_figure

    log, legs = mission
    figure = {"current": CURRENT, "max_force": MAX_FORCE, "title": "tour"}
    assert gc.isenabled()
    paused = render_mission_figure("depth_pitch.png", log, legs, **figure)
    assert gc.isenabled()
    drawn = io.BytesIO()
    mission_figure("depth_pitch.png", log, legs, **figure).savefig(drawn, dpi=DPI, format="png",
                                                                   pil_kwargs={"compress_level": PNG_COMPRESSION})
    assert paused == drawn.getvalue() and paused[:8] == PNG_SIGNATURE
    gc.disable()
    try:
        render_mission_figure("depth_pitch.png", log, legs, **figure)
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_the_plan_view_draws_every_legs_geometry(mission):
    log, legs = mission
    axis = plan_figure(log, legs, current=CURRENT, title="tour").axes[0]
    circles = [patch for patch in axis.patches if isinstance(patch, Circle)]
    arrows = [patch for patch in axis.patches if isinstance(patch, FancyArrowPatch)]
    assert sorted((c.center, c.radius) for c in circles) == [((50.0, 225.0), 5.0), ((80.0, 250.0), 2.0)]
    assert len(arrows) == 2  # the line's direction and the circle's
    ends = [np.array(arrow._posA_posB) for arrow in arrows]  # (tail, head) in data (east, north)
    line_arrow = next(end for end in ends if abs(end[1, 0] - end[0, 0]) < 1e-9)  # the one along east = 50
    assert line_arrow[0, 0] == 50.0 and line_arrow[1, 1] > line_arrow[0, 1]  # mid-line, pointing north
    assert 0.0 < line_arrow[0, 1] < line_arrow[1, 1] < 200.0
    segments = [(tuple(line.get_xdata()), tuple(line.get_ydata())) for line in axis.lines]
    assert ((50.0, 50.0), (0.0, 200.0)) in segments  # the line from (0, 50) to (200, 50), east horizontal
    assert ((80.0,), (250.0,)) in segments  # the goto target
    labels = axis.get_legend().get_texts()
    texts = [text.get_text() for text in labels]
    assert all(any(leg.name in text for text in texts) for leg in legs)
    assert "start" in texts and "end" in texts
    assert any("current 0.36 m/s" in text for text in texts)
    assert axis.get_xlabel() == "east y (m)" and axis.get_ylabel() == "north x (m)"
    assert axis.get_aspect() == 1.0


def test_the_path_is_coloured_by_leg(mission):
    log, legs = mission
    axis = plan_figure(log, legs, current=CURRENT, title="tour").axes[0]
    by_label = {line.get_label(): line for line in axis.lines}
    for leg in legs:
        line = next(line for label, line in by_label.items() if label.startswith(f"{leg.index}: {leg.name}"))
        assert line.get_color() == leg_color(leg.index)
        rows = log["leg"] == leg.index
        assert line.get_xdata()[0] == log["y"][rows][0] and line.get_ydata()[0] == log["x"][rows][0]


def test_the_circle_arrow_follows_the_direction():
    t = np.arange(10.0)
    log = _log({"t": t}, t.size)
    for direction, sign in (("ccw", -1.0), ("cw", 1.0)):
        leg = LegInfo(index=0, name="c", vertical_mode="depth", horizontal_mode="circle",
                      geometry={"center": (0.0, 0.0), "radius": 10.0, "direction": direction}, until={},
                      start_time=0.0, end_time=9.0, end_condition_met=False)
        axis = plan_figure(log, [leg], current=(0.0, 0.0, 0.0), title="c").axes[0]
        arrow, = [patch for patch in axis.patches if isinstance(patch, FancyArrowPatch)]
        posA, posB = arrow._posA_posB
        assert np.sign(posB[0] - posA[0]) == sign  # at the north point, ccw on the map heads west


def test_no_current_no_current_arrow(mission):
    log, legs = mission
    axis = plan_figure(log, legs, current=(0.0, 0.0, 0.0), title="still water").axes[0]
    assert not any("current" in text.get_text() for text in axis.get_legend().get_texts())
    assert not any("current" in text.get_text() for text in axis.texts)


#: A geometry of each horizontal mode that has one (goto without tolerance: the default 2 m).
MODE_GEOMETRY = {"line": {"start": (0.0, 0.0), "end": (0.0, 30.0)},
                 "circle": {"center": (5.0, 5.0), "radius": 3.0, "direction": "ccw"},
                 "goto": {"target": (10.0, -4.0)}}
MODE_LEG_SECONDS = 30.0


def _mode_leg(index: int, mode: str) -> LegInfo:
    start = index * MODE_LEG_SECONDS
    return LegInfo(index=index, name=mode, vertical_mode="depth", horizontal_mode=mode,
                   geometry=MODE_GEOMETRY.get(mode, {}), until={}, start_time=start,
                   end_time=start + MODE_LEG_SECONDS - DT, end_condition_met=True)


def _mode_log(legs: int) -> TickLog:
    t = np.arange(0.0, legs * MODE_LEG_SECONDS, DT)
    return _log({"t": t, "leg": np.floor(t / MODE_LEG_SECONDS), "x": np.sin(t), "y": t % MODE_LEG_SECONDS, "z": 1.0,
                 "V_vertical": 0.5, "V_horizontal": 0.2}, t.size)


def test_every_figure_draws_a_leg_of_every_horizontal_mode(tmp_path):
    """write_mission_figures of one log holding a leg of each horizontal mode (drawn once, so that every figure
    meets every mode in one set of PNGs) writes every figure as a PNG. Planted bug it catches: the rows mode left
    out of the path error's lookup of the modes (a KeyError for that leg)."""
    legs = [_mode_leg(index, mode) for index, mode in enumerate(HORIZONTAL_MODES)]
    log = _mode_log(len(legs))
    paths = write_mission_figures(log, legs, current=(0.0, 0.5, 0.0), max_force=MAX_FORCE, title="every mode",
                                  out_dir=tmp_path)
    assert [path.name for path in paths] == list(figure_names(log))
    assert all(path.read_bytes()[:8] == PNG_SIGNATURE for path in paths)


@pytest.mark.parametrize("mode", HORIZONTAL_MODES)
def test_every_horizontal_mode_draws_its_plan(mode):
    """The plan view of a leg of each horizontal mode: a circle for the circle leg and for the goto leg, whose
    radius is the default 2 m tolerance; none for the others. Planted bug it catches: the goto tolerance drawn
    from a missing key as 0 (radius 0)."""
    axis = plan_figure(_mode_log(1), [_mode_leg(0, mode)], current=(0.0, 0.5, 0.0), title=mode).axes[0]
    expected_circles = {"circle": 1, "goto": 1}.get(mode, 0)
    assert sum(isinstance(patch, Circle) for patch in axis.patches) == expected_circles
    if mode == "goto":
        assert next(p for p in axis.patches if isinstance(p, Circle)).radius == 2.0


def _plan_view_of(path):
    """plan.png's axis for every leg of the mission file ``path`` as planned (no flight: an empty log)."""
    from maresim.flight.mission_run import planned_legs
    from maresim.mission.loading import load_mission

    empty = TickLog(columns=("t", "leg", "x", "y", "x_est", "y_est"), data=np.zeros((0, 6)))
    return plan_figure(empty, planned_legs(load_mission(path)), current=(0.0, 0.0, 0.0), title=path.stem).axes[0]


@pytest.mark.parametrize("path", plan_from_toml.shipped_mission_files(),
                         ids=lambda path: path.relative_to(plan_from_toml.SHIPPED).as_posix())
def test_the_plan_view_draws_every_shipped_missions_plan_as_its_file_gives_it(path):
    """plan.png of each shipped mission's legs, against the mission file read with tomllib (plan_from_toml.py):
    a dashed line (x east, y north) through each line's ends and each waypoints path's points, one through
    each rows path (each row's ends in the order flown, half circles between) with "row k" written at each
    row's first point; a circle patch (centre (east, north)) for each circle and goto tolerance, dashed for a
    path and dotted for a tolerance; each marked point drawn; nothing else dashed. Planted: the rows mode
    dropped from plan.png; the polylines drawn as (north, east); the row labels at each row's last point."""
    axis = _plan_view_of(path)
    expected = [plan for plan in map(plan_from_toml.expected_plan, (leg.get("horizontal")
                                                                   for leg in plan_from_toml.mission_legs(path)))
                if plan is not None]
    dashed = [np.column_stack([line.get_ydata(), line.get_xdata()]) for line in axis.lines
              if line.get_linestyle() == "--"]  # (north, east)
    paths = [np.asarray(points, float) for plan in expected for points in plan["paths"]]
    rows = [plan for plan in expected if plan["rows"] is not None]
    assert len(dashed) == len(paths) + len(rows)
    for points in paths:
        assert any(line.shape == points.shape and np.max(np.abs(line - points)) < 1e-9 for line in dashed), points
    labels = sorted((text.get_text(), tuple(text.xy)) for text in axis.texts)
    written = []
    for plan, horizontal in zip(rows, (leg["horizontal"] for leg in plan_from_toml.mission_legs(path)
                                       if leg.get("horizontal", {}).get("mode") == "rows")):
        first = plan["rows"][0][0]
        line = next(line for line in dashed if np.max(np.abs(line[0] - first)) < 1e-9)
        starts = plan_from_toml.check_rows_path(line, horizontal)
        written += [(f"row {k}", (line[i, 1], line[i, 0])) for k, i in enumerate(starts)]
    assert labels == sorted(written)
    circles = sorted((patch.center, patch.radius, patch.get_linestyle()) for patch in axis.patches
                     if isinstance(patch, Circle))
    assert circles == sorted(((float(c[1]), float(c[0])), float(r), "--" if direction else ":")
                             for plan in expected for c, r, direction in plan["circles"])
    marked = {(x, y) for line in axis.lines if line.get_linestyle() == "None"
              for x, y in zip(line.get_xdata(), line.get_ydata())}
    assert all((float(p[1]), float(p[0])) in marked for plan in expected for p in plan["points"])


def test_a_horizontal_mode_without_a_plan_declaration_is_refused_when_registered():
    """Every horizontal mode declares its plan or NO_PLAN: a registry holding one without (its Mode's ``plan``
    unset) fails to import, naming the mode; a mode with a geometry cannot say NO_PLAN, nor one without a
    geometry give a plan. Planted: the registry's check_plans call removed (the import passes); the
    NO_PLAN consistency check of Mode removed."""
    import dataclasses
    import subprocess
    import sys

    from maresim.control.mode import check_plans
    from maresim.guidance import heading, line
    from maresim.control.plan_geometry import NO_PLAN

    script = ("import dataclasses, importlib\n"
              "import maresim.guidance.heading as heading, maresim.guidance.registry as registry\n"
              "heading.MODE = dataclasses.replace(heading.MODE, plan=None)\n"
              "importlib.reload(registry)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "horizontal mode heading: declares no plan geometry" in done.stderr, done.stderr
    with pytest.raises(ValueError, match="line: declares no plan geometry"):
        check_plans((heading.MODE, dataclasses.replace(line.MODE, plan=None)))
    with pytest.raises(ValueError, match="mode line: a mode with a geometry declares its plan"):
        dataclasses.replace(line.MODE, plan=NO_PLAN)
    with pytest.raises(ValueError, match="mode heading: a mode with a geometry declares its plan"):
        dataclasses.replace(heading.MODE, plan=line.MODE.plan)


def test_every_kind_of_marked_point_has_a_style():
    """plan.png styles each kind a plan may mark (plan_geometry.POINT_KINDS), so none is drawn by chance or
    not at all. Planted: the "center" style removed."""
    from maresim.control.plan_geometry import POINT_KINDS
    from maresim.report.mission_figures import POINT_STYLES

    assert sorted(POINT_STYLES) == sorted(POINT_KINDS)


def test_depth_points_down_and_every_leg_is_marked_and_named(mission):
    log, legs = mission
    depth, pitch = depth_pitch_figure(log, legs, title="tour").axes
    bottom, top = depth.get_ylim()
    assert bottom > top  # depth grows downwards
    names = [text.get_text().strip() for text in depth.texts]
    assert names == [leg.name for leg in legs]
    boundaries = [line.get_xdata()[0] for line in depth.lines if line.get_linestyle() == "-"
                  and line.get_label().startswith("_")]
    assert [leg.start_time for leg in legs] == boundaries
    plotted = next(line for line in pitch.lines if line.get_label() == "theta_ref")
    assert np.nanmax(plotted.get_ydata()) == pytest.approx(10.0)  # degrees


def test_thrust_limits_are_marked_per_thruster(mission):
    log, legs = mission
    limits = np.array([21.5, 20.0, 15.0, 10.0])
    figure = thrusts_figure(log, legs, max_force=limits, title="tour")
    assert len(figure.axes) == 4
    for axis, limit in zip(figure.axes, limits):
        levels = sorted(line.get_ydata()[0] for line in axis.lines if line.get_linestyle() == "--")
        assert levels == [-limit, limit]
        assert axis.get_ylim()[1] >= 1.15 * limit
    with pytest.raises(ValueError, match="max_force has 2 entries"):
        thrusts_figure(log, legs, max_force=np.ones(2), title="x")


def test_lyapunov_zero_and_nan_do_not_break_the_log_axis(mission):
    """Each V on its own log panel spanning LYAPUNOV_DECADES below 3x its largest value (taken from the log
    here); V = 0 drawn at the panel's bottom, NaN a gap. Planted: both panels' limits from V_vertical;
    zeros left at 0 (a log-axis warning)."""
    log, legs = mission
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figure = lyapunov_figure(log, legs, title="tour")
        figure.canvas.draw()
    assert len(figure.axes) == 2
    for axis, name in zip(figure.axes, ("V_vertical", "V_horizontal")):
        assert axis.get_yscale() == "log"
        top = 3.0 * np.nanmax(log[name])
        assert axis.get_ylim() == pytest.approx((top * 10.0 ** -LYAPUNOV_DECADES, top))
        line = next(line for line in axis.lines if line.get_label() == f"{name}: largest of each stretch").get_ydata()
        assert np.nanmax(line) == pytest.approx(np.nanmax(log[name]))
        if name == "V_vertical":
            assert np.nanmin(line) == pytest.approx(top * 10.0 ** -LYAPUNOV_DECADES)  # zeros drawn at the bottom
        else:  # NaN stays a gap: where a whole run of ticks is NaN
            run = -(-len(log) // LYAPUNOV_RUNS)
            padded = np.zeros(-(-len(log) // run) * run)
            padded[:len(log)] = log[name]
            runs = np.isnan(padded).reshape(-1, run).all(axis=1)
            assert np.isnan(line).sum() == runs.sum() + runs[-1] > 0  # the last run drawn to the last tick too


def _text_boxes(figure) -> list:
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    return [(text.get_text().strip(), text.get_window_extent(renderer))
            for text in figure.axes[0].texts if text.get_visible()]


def test_leg_names_do_not_overlap():
    """Legs starting 1 s apart in a 700 s run (the tour's dive and hold): every name is shown and no two
    boxes meet; a leg far from them keeps its name at the top. Planted: names left where they are drawn
    (the first two overlap)."""
    t = np.arange(0.0, 700.0, 0.5)
    starts = (0.0, 1.0, 2.0, 350.0)
    leg_column = np.searchsorted(np.asarray(starts), t, side="right") - 1.0
    log = _log({"t": t, "leg": leg_column, "z": 1.0, "z_ref": 1.0}, t.size)
    names = ("dive", "depth and pitch hold", "line", "circle")
    legs = [LegInfo(index=k, name=name, vertical_mode="depth", horizontal_mode="velocity", geometry={}, until={},
                    start_time=start, end_time=(starts[k + 1] if k + 1 < len(starts) else 699.5),
                    end_condition_met=True) for k, (name, start) in enumerate(zip(names, starts))]
    for build in (lambda: depth_pitch_figure(log, legs, title="t"), lambda: lyapunov_figure(log, legs, title="t"),
                  lambda: path_error_figure(log, legs, title="t")):
        boxes = _text_boxes(build())
        assert [name for name, _ in boxes if name in names] == list(names)
        shown = [box for name, box in boxes if name in names]
        for i, a in enumerate(shown):
            for b in shown[i + 1:]:
                assert not a.overlaps(b)
        tops = [box.y1 for box in shown]
        assert tops[3] == pytest.approx(tops[0]) and tops[1] < tops[0] and tops[2] < tops[1]


def test_the_path_error_is_the_true_distance_to_each_legs_path_with_its_requirements(mission):
    """path_error.png draws, per leg with a path, the true path error written here from the mission's
    geometry (the line runs north along y = 50: cross-track y - 50, + to the right; the circle: distance
    to its centre minus 5 m; the goto: distance to its target), and each requirement the mission sets for
    that family as a line over the leg's times. Planted: the cross-track's sign flipped; the error taken
    from the logged cross_track (the controller's); the circle's bound drawn on the line leg."""
    log, legs = mission
    requirements = {"cross_track_max": 2.0, "radial_rms": 0.7, "hold_max": 3.0, "depth_rms": 0.1}
    figure = path_error_figure(log, legs, title="tour", requirements=requirements)
    signed, size = figure.axes
    x, y, t = log["x"], log["y"], log.t
    expected = {"line": y - 50.0, "circle": np.hypot(x - 225.0, y - 50.0) - 5.0,
                "goto": np.hypot(x - 250.0, y - 80.0)}
    drawn = {line.get_label(): line for line in signed.lines}
    assert sorted(label for label in drawn if not label.startswith("_")) == ["1: line (line)", "2: circle (circle)",
                                                                             "3: hold (goto)"]
    for leg in legs:
        if leg.horizontal_mode not in expected:
            continue
        line = drawn[f"{leg.index}: {leg.name} ({leg.horizontal_mode})"]
        rows = np.flatnonzero(np.isin(t, line.get_xdata()))
        assert np.allclose(line.get_ydata(), expected[leg.horizontal_mode][rows], atol=1e-12)
        assert line.get_color() == leg_color(leg.index)
    assert np.max(drawn["1: line (line)"].get_ydata()) > 5.0  # the approach from the right: positive
    bounds = {line.get_label(): (tuple(line.get_xdata()), tuple(line.get_ydata())) for line in size.lines
              if line.get_label().startswith("requirement")}
    line_leg, circle_leg, goto_leg = legs[1], legs[2], legs[3]
    assert bounds == {"requirement cross_track_max = 2 m": ((line_leg.start_time, line_leg.end_time), (2.0, 2.0)),
                      "requirement radial_rms = 0.7 m": ((circle_leg.start_time, circle_leg.end_time), (0.7, 0.7)),
                      "requirement hold_max = 3 m": ((goto_leg.start_time, goto_leg.end_time), (3.0, 3.0))}
    assert size.get_yscale() == "log" and size.get_ylim()[0] >= 0.8 * PATH_ERROR_FLOOR


def test_the_estimate_error_is_the_estimate_minus_the_truth_within_its_two_sigma_band(mission):
    """estimate.png: x_est - x and y_est - y of the log (north and east panels) and a band of +-2 sigma_x,
    +-2 sigma_y. Planted: x - x_est; the band one sigma wide; the east panel drawn from sigma_x."""
    log, legs = mission
    n = len(log)
    t = log.t
    columns = {name: log[name] for name in log.columns}
    columns.update(x_est=log["x"] + 0.3 * np.sin(t / 7.0), y_est=log["y"] - 0.2, sigma_x=0.5 + 0.1 * np.cos(t),
                   sigma_y=np.full(n, 0.25))
    estimated = _log(columns, n)
    assert figure_names(estimated) == FIGURE_NAMES
    figure = estimate_figure(estimated, legs, title="tour")
    for axis, (error, sigma) in zip(figure.axes, ((0.3 * np.sin(t / 7.0), 0.5 + 0.1 * np.cos(t)),
                                                  (np.full(n, -0.2), np.full(n, 0.25)))):
        line = next(line for line in axis.lines if "_est -" in line.get_label())
        assert np.allclose(line.get_xdata(), t) and np.allclose(line.get_ydata(), error, atol=1e-12)
        band, = axis.collections
        edges = np.concatenate([path.vertices for path in band.get_paths()])
        assert np.max(edges[:, 1]) == pytest.approx(2.0 * np.max(sigma))
        assert np.min(edges[:, 1]) == pytest.approx(-2.0 * np.max(sigma))


def test_all_nan_and_empty_logs_still_give_every_figure(tmp_path):
    t = np.arange(0.0, 5.0, 0.5)
    nan_log = _log({"t": t, **{name: np.nan for name in ("x", "y", "z", "theta", "V_vertical", "V_horizontal")}},
                   t.size)
    leg = LegInfo(index=0, name="blank", vertical_mode="velocity", horizontal_mode="velocity", geometry={},
                  until={}, start_time=0.0, end_time=4.5, end_condition_met=False)
    empty = _log({}, 0)
    for name, log in (("nan", nan_log), ("empty", empty)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            paths = write_mission_figures(log, [leg], current=CURRENT, max_force=MAX_FORCE, title=name,
                                          out_dir=tmp_path / name)
        assert len(paths) == 6 and all(path.read_bytes()[:8] == PNG_SIGNATURE for path in paths)


def test_long_series_are_thinned_keeping_peaks_and_gaps():
    t = 0.01 * np.arange(100_000)
    values = np.sin(t)
    values[12_345] = 30.0    # a one-tick spike
    values[50_000:50_500] = np.nan  # a 5 s gap
    thin_t, thin = envelope(t, values, bins=1000)
    assert thin.size <= 2000 and np.all(np.diff(thin_t) > 0)
    assert np.nanmax(thin) == 30.0 and thin_t[np.nanargmax(thin)] == t[12_345]
    assert np.nanmin(thin) == np.nanmin(values)
    assert np.isnan(thin).any() and not np.isnan(thin[thin_t < 499.0]).any()
    short_t, short = envelope(t[:1500], values[:1500], bins=1000)
    assert short.size == 1500  # short series are drawn as they are
