"""Notebook use (issue 19, item 3): a FlightResult that shows itself in a few lines (and as HTML), its figures
as matplotlib Figures in memory, a run folder reopened as a FlightResult, and read_log giving what pyarrow
reads from the folder."""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from matplotlib.figure import Figure

import maresim
from maresim.errors import InputError
from maresim.missions import DEFAULT_MISSION
from maresim.report.mission_figures import FIGURE_NAMES

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "missions" / "paper" / "line.toml"
TOUR = tomllib.loads(DEFAULT_MISSION.read_text())
STEMS = [name.removesuffix(".png") for name in FIGURE_NAMES]


@pytest.fixture(scope="module")
def tour():
    return maresim.fly(DEFAULT_MISSION)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The line mission (697 s: three parts of the log) streamed into a folder."""
    out = tmp_path_factory.mktemp("notebook") / "line"
    maresim.run(LINE, out, seed=2, plots=False)  # the tests draw what they look at from its log
    return out


def test_repr_is_a_few_lines_naming_the_status_the_legs_and_the_figures(tour):
    """repr() is the headline, one line per leg (its name as in the mission file) and the figures' names:
    under 2,000 characters (22,752 before: the dataclass's repr of everything). Planted: the dataclass's own
    repr fails the length; a leg line left out fails the leg names."""
    text = repr(tour)
    lines = text.splitlines()
    assert len(text) < 2000 and len(lines) == len(TOUR["legs"]) + 2
    assert tour.status in lines[0] and TOUR["name"] in lines[0]
    for leg, line in zip(TOUR["legs"], lines[1:-1]):
        assert repr(leg["name"]) in line
    assert all(stem in lines[-1] for stem in STEMS)


def test_repr_of_many_legs_stops_after_a_dozen():
    """A 30-leg mission shows SHOWN_LEGS legs and says how many more. Planted: every leg listed fails."""
    legs = [{"name": f"hold{i}", "vertical": {"mode": "depth", "depth": 3.0},
             "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.5}, "until": {"time": 1.0}}
            for i in range(30)]
    result = maresim.fly({"name": "many", "seed": 1, "max_time": 40.0,
                          "start": {"position": [0.0, 0.0, 3.0], "attitude_deg": [0.0, 0.0, 0.0]}, "legs": legs})
    lines = repr(result).splitlines()
    assert len(lines) == maresim.api.SHOWN_LEGS + 3
    assert f"and {30 - maresim.api.SHOWN_LEGS} more legs" in lines[-2]


def test_the_html_repr_is_a_table_of_the_legs_with_the_text_escaped(tour):
    """_repr_html_ has one row per leg under a header, and a mission name with markup is escaped. Planted: the
    name put in unescaped fails."""
    html = tour._repr_html_()
    assert html.count("<tr>") == len(TOUR["legs"]) + 1
    data = {**TOUR, "name": "<i>tour&co", "max_time": 5.0}
    odd = maresim.fly(data)._repr_html_()
    assert "&lt;i&gt;tour&amp;co" in odd and "<i>tour" not in odd


def test_plot_draws_the_figures_in_memory_and_saves_nothing(tour, tmp_path, monkeypatch):
    """r.plot() is every figure of the run as a matplotlib Figure by name, r.plot("plan") the plan view alone
    (its start marker at the mission file's start, its end marker at the last logged position); no file is
    written. Planted: plot("plan") giving the depth figure, or the figures saved into the working folder."""
    monkeypatch.chdir(tmp_path)
    figures = tour.plot()
    assert list(figures) == STEMS and all(isinstance(figure, Figure) for figure in figures.values())
    plan = tour.plot("plan")
    assert isinstance(plan, Figure) and tour.plot("plan.png").axes[0].get_title() == plan.axes[0].get_title()
    markers = {line.get_label(): (line.get_xdata()[0], line.get_ydata()[0]) for line in plan.axes[0].lines}
    north, east, _ = TOUR["start"]["position"]
    assert markers["start"] == pytest.approx((east, north), abs=1e-9)
    assert markers["end"] == pytest.approx((tour.log.y.iloc[-1], tour.log.x.iloc[-1]), abs=1e-9)
    assert os.listdir(tmp_path) == []
    with pytest.raises(InputError, match="no such figure"):
        tour.plot("nothing")


def test_open_run_gives_the_folder_as_a_flight_result(folder, tmp_path):
    """open_run(folder): the summary is summary.json's (less complete, files and log, as a flown result's), the
    legs' times those it
    lists, the log what pyarrow reads from log.parquet, and the figures draw from it; saved again, it writes
    the same legs. Planted: the legs taken from the mission as planned (no times) fails; save() drawing from
    the missing figure log (None) fails."""
    saved = json.loads((folder / "summary.json").read_text())
    opened = maresim.open_run(folder)
    assert opened.summary == {key: value for key, value in saved.items() if key not in ("complete", "files", "log")}
    assert opened.summary.keys() == maresim.fly(opened.mission).summary.keys()  # the same keys as a flown result
    assert opened.status == saved["status"] and opened.mission.mission.seed == 2
    assert [(leg.start_time, leg.end_time, leg.end_condition_met) for leg in opened.legs] == [
        (leg["start_time"], leg["end_time"], leg["end_condition_met"]) for leg in saved["legs"]]
    table = pq.read_table(folder / "log.parquet", columns=["t", "z"])
    assert np.array_equal(opened.read_log(["z"]).z.to_numpy(), table.column("z").to_numpy())
    markers = {line.get_label(): (line.get_xdata()[0], line.get_ydata()[0])
               for line in opened.plot("plan").axes[0].lines}
    assert markers["start"] == pytest.approx((0.0, 0.0), abs=1e-9)  # the file's start = [0.0, 0.0, 2.0]
    assert "paper-line" in repr(opened)
    opened.save(tmp_path / "copy")
    assert json.loads((tmp_path / "copy" / "summary.json").read_text())["legs"] == saved["legs"]
    assert (tmp_path / "copy" / "plan.png").stat().st_size > 0


def test_open_run_refuses_a_folder_without_a_summary(folder, tmp_path):
    """A folder a run was killed in (its log, no summary.json) is refused, naming the missing file; the log
    stays. Planted: opening without the check fails on a KeyError deep inside, not an InputError."""
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "log.parquet").symlink_to(folder / "log.parquet")
    (killed / "mission.toml").write_bytes((folder / "mission.toml").read_bytes())
    with pytest.raises(InputError, match="no summary.json here"):
        maresim.open_run(killed)


def test_read_log_is_what_pyarrow_reads_column_for_column(folder):
    """Every column of read_log() of a three-part log equals pyarrow's read of log.parquet: floats bit for bit,
    categoricals their labels; a leg and time window are those rows of pyarrow's table. Planted: the
    categorical lookup shifted by one fails; the time window's end dropped fails the row count."""
    opened = maresim.open_run(folder)
    frame = opened.read_log()
    table = pq.read_table(folder / "log.parquet")
    assert list(frame.columns) == table.column_names and len(frame) == table.num_rows
    assert len(list((folder / "log.parquet").glob("part-*.parquet"))) == 3
    for name in table.column_names:
        truth = table.column(name).to_numpy()
        if name in opened.run.log.categories:
            assert list(frame[name].astype(str)) == list(truth.astype(str)), name
        else:
            assert np.array_equal(frame[name].to_numpy().view(np.uint64), truth.view(np.uint64)), name
    window = opened.read_log(["x"], legs=[0], start=100.0, end=400.0)
    t = table.column("t").to_numpy()
    assert np.array_equal(window.t.to_numpy(), t[(t >= 100.0) & (t <= 400.0)])
    assert window.attrs["units"] == {"t": "s", "x": "m"}


def test_a_log_read_from_one_part_can_be_changed(tmp_path):
    """A one-part log's columns are pyarrow's read-only memory; the DataFrame's are the caller's to change.
    Planted: the copy of a read-only column left out fails the assignment."""
    short = maresim.run(maresim.load_mission(LINE, overrides={"max_time": 30.0}), tmp_path / "short", plots=False)
    frame = short.read_log(["z"])
    frame.loc[0, "z"] = -1.0
    assert frame.z.iloc[0] == -1.0
    whole = short.log
    whole.loc[0, "x"] = 5.0
    assert whole.x.iloc[0] == 5.0


def test_the_figures_listed_and_drawn_are_those_the_run_writes(tour, saved_line):
    """repr() and plot() name the figures `maresim run` writes for that run: the tour (on [positioning]) has
    estimate.png, the paper's line on the true state does not, and plot("estimate") there is refused. What
    save writes for the line is the session's saved_line (tests/conftest.py: that file flown and saved once).
    Planted and caught: the reprs and plot() listing every figure of FIGURE_NAMES (estimate on a true-state run)."""
    line = maresim.fly("paper/line")
    written = {path.name.removesuffix(".png") for path in saved_line[1] if path.suffix == ".png"}
    assert "estimate" not in written and "estimate" not in repr(line) and "estimate" not in line._repr_html_()
    assert set(line.plot()) == written
    with pytest.raises(InputError, match="name = 'estimate': no such figure"):
        line.plot("estimate")
    assert "estimate" in repr(tour)
