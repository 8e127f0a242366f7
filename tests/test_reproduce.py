"""maresim reproduce: one self-contained report of section IV's experiments, checked in a real headless browser."""

from __future__ import annotations

import base64
import errno
import json
import os
import struct
import subprocess
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from typer.testing import CliRunner

from maresim.cli import app
from maresim.flight.mission_run import summary_of
from maresim.report import experiments as ex
from maresim import reproduce as rp

CHROMIUM = Path("/usr/bin/chromium")
WINDOW = (1200, 3000)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SECTIONS = ("experiment-A", "experiment-B", "fig-17", "experiment-C", "experiment-D")


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    return rp.reproduce(tmp_path_factory.mktemp("reproduce"))


class _Page(HTMLParser):
    """Every tag with its attributes, and which section each image and table is in."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.section: str | None = None
        self.images: dict[str | None, int] = {}
        self.tables: dict[str | None, int] = {}
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        self.tags.append((tag, attributes))
        if tag == "section":
            self.section = attributes.get("id")
        elif tag == "img":
            self.images[self.section] = self.images.get(self.section, 0) + 1
        elif tag == "table":
            self.tables[self.section] = self.tables.get(self.section, 0) + 1

    def handle_endtag(self, tag):
        if tag == "section":
            self.section = None

    def handle_data(self, data):
        self.text.append(data)


def _page(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def _png_size(png: bytes) -> tuple[int, int]:
    """(width, height) from the PNG's IHDR chunk."""
    assert png.startswith(PNG_SIGNATURE)
    return struct.unpack(">II", png[16:24])


def test_report_and_figures_are_written(reproduction):
    assert reproduction.report == reproduction.out_dir / "report.html" and reproduction.report.is_file()
    names = [path.name for path in reproduction.figures]
    assert names == [name for experiment in rp.EXPERIMENTS for name, _, _ in experiment.figures]
    for path in reproduction.figures:
        png = path.read_bytes()
        assert png.startswith(PNG_SIGNATURE) and len(png) > 20_000, path
    assert {(key, variant) for key in rp.PAPER_FILES for variant in rp.VARIANTS} == set(reproduction.flights)
    assert not reproduction.failures
    assert all(flown.status == "completed" for flown in reproduction.flights.values())


def test_report_is_self_contained(reproduction):
    text = reproduction.report.read_text(encoding="utf-8")
    assert "http://" not in text and "https://" not in text
    assert "url(" not in text and "@import" not in text
    page = _page(reproduction.report)
    assert not [tag for tag, _ in page.tags if tag in ("script", "link", "iframe", "object", "embed")]
    images = [attributes for tag, attributes in page.tags if tag == "img"]
    assert len(images) == len(reproduction.figures)
    for attributes, path in zip(images, reproduction.figures):
        source = attributes["src"]
        assert source.startswith("data:image/png;base64,")
        assert base64.b64decode(source.split(",", 1)[1]) == path.read_bytes()  # the PNG as written
        assert attributes.get("alt")
    for tag, attributes in page.tags:
        assert tag == "img" or "src" not in attributes
        assert attributes.get("href", "#").startswith("#")  # only links within the page


def test_report_has_a_header_and_per_experiment_text_figures_and_a_table(reproduction):
    page = _page(reproduction.report)
    sections = [attributes["id"] for tag, attributes in page.tags if tag == "section"]
    assert sections == list(SECTIONS)
    for section in SECTIONS:
        assert page.images.get(section, 0) >= 1 and page.tables.get(section, 0) == 1, section
    text = " ".join(page.text)
    for label in ("maresim", "date", "machine", "estimator in the loop"):
        assert label in text
    assert rp._version() in text and "UTC" in text
    for variant in rp.VARIANTS:  # every table's columns name the variants
        assert text.count(rp.VARIANT_LABELS[variant]) >= len(SECTIONS)


def test_tables_measure_every_figure_on_the_true_state(reproduction):
    assert list(reproduction.tables) == list(SECTIONS)
    for table in reproduction.tables.values():
        assert table.columns[1:] == [rp.VARIANT_LABELS[variant] for variant in rp.VARIANTS]
        assert "Columns:" in table.note
        for label, true_state, positioning in table.rows:
            if not label.startswith(("position estimate", "acoustic fixes")):
                assert true_state != "\u2014", (table.caption, label)
    vertical = ex.vertical_figures(reproduction.flights["vertical", "true_state"])
    rows = {row[0]: row for row in reproduction.tables["experiment-A"].rows}
    assert rows["time to reach 1.5 m in the dive at w = 0.5 m/s (s)"][1] == f"{vertical['dive_time']:.2f}"


def _true_cross_track(reproduction, key: str, variant: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, e) of the line leg's ticks but the last (the final state): e, the signed distance of the true
    position to the right of the line of the mission file."""
    mission = tomllib.loads((rp.PAPER_MISSIONS / rp.PAPER_FILES[key]).read_text(encoding="utf-8"))
    (x1, y1), (x2, y2) = mission["legs"][0]["horizontal"]["start"], mission["legs"][0]["horizontal"]["end"]
    heading = np.arctan2(y2 - y1, x2 - x1)
    log = reproduction.flights[key, variant].log
    leg = np.flatnonzero(log["leg"] == 0)[:-1]
    return log.t[leg], -(log["x"][leg] - x1) * np.sin(heading) + (log["y"][leg] - y1) * np.cos(heading)


def test_the_line_figures_of_the_report_are_those_of_the_summary(reproduction):
    """The line tables give summary.json's time_to_converge, cross_track_rms and cross_track_max (docs/missions.md:
    from the first tick within 1 m of the line to the end of the leg), by those names, equal to the run's
    summary and to the definition applied to the true position and the mission file's line (measured: equal
    to 2e-6 m; the RMS 0.212 m on the true state, 0.304 m on fixes; the old window gave 2.5e-05 m RMS and
    0.0003 m max on the true state). Planted: the report's old line_figures (within 1 m for good, from 100 s
    after): the table's rows differ from the summary's (and their labels lose the summary's names)."""
    tables = {"line": reproduction.tables["experiment-B"],
              **{key: reproduction.tables["fig-17"] for key in rp.LINE_SPEEDS}}
    for key, table in tables.items():
        rows = {row[0]: row[1:] for row in table.rows}
        speed = "" if key == "line" else f"u = {rp.LINE_SPEEDS[key]:.2f} m/s: "
        names = ex.SUMMARY_LINE_FIGURES if key == "line" else ("time_to_converge",)
        for column, variant in enumerate(rp.VARIANTS):
            summary = summary_of(reproduction.flights[key, variant])["legs"][0]
            t, e = _true_cross_track(reproduction, key, variant)
            first = int(np.flatnonzero(np.abs(e) <= 1.0)[0])
            truth = {"time_to_converge": t[first], "cross_track_rms": np.sqrt(np.mean(e[first:] ** 2)),
                     "cross_track_max": np.abs(e[first:]).max()}
            for name in names:
                label = speed + rp.SUMMARY_LINE_LABELS[name]
                assert label.startswith(speed + name + ":")
                digits = 1 if name == "time_to_converge" else 4
                assert rows[label][column] == f"{summary[name]:.{digits}f}", (key, variant, name)
                assert summary[name] == pytest.approx(truth[name], abs=1e-5), (key, variant, name)
        if key == "line":  # the approach's overshoot counts: far above the old window's 0.0003 m
            assert 0.1 < summary_of(reproduction.flights[key, "true_state"])["legs"][0]["cross_track_max"]


def _no_estimate(flights):
    """The flights with the true-state runs in the positioning slots: a report where no run flew on fixes."""
    return {(key, variant): flights[key, "true_state"] for key, variant in flights}


def _labels(figure) -> list[str]:
    return [line.get_label() for axis in figure.axes for line in axis.get_lines()]


def test_plan_views_draw_the_fixes_and_the_estimate(reproduction):
    """Catches a plan view that leaves out the fixes or the estimate the controllers flew on."""
    flights = reproduction.flights
    drawn = [label for label in _labels(rp.line_plan_figure(flights)) if label.startswith("acoustic fixes")]
    assert drawn
    fixes = ex.fixes(flights["line", "positioning"].log)
    assert sum(len(points) for points in fixes.values()) > 100  # 0.5 Hz over about 700 s
    assert "estimate" in _labels(rp.line_plan_figure(flights))


def test_report_of_runs_without_an_estimate_is_written_all_the_same(reproduction, tmp_path):
    """Catches a report that breaks, or draws and tabulates an estimate, when no run logged one."""
    flights = _no_estimate(reproduction.flights)
    written = rp.write_report(flights, tmp_path)
    assert not written.estimator_in_loop
    labels = _labels(rp.circle_plan_figure(flights))
    assert not any(label.startswith(("acoustic fixes", "estimate")) for label in labels)
    for table in written.tables.values():
        assert not any(row[0].startswith("position estimate") for row in table.rows)
    assert "logged no estimate" in written.report.read_text(encoding="utf-8")
    assert [path.name for path in written.figures] == [path.name for path in reproduction.figures]


def test_cli_reproduce_prints_where_it_wrote(reproduction, monkeypatch):
    asked = []

    def fake(out_dir):
        asked.append(out_dir)
        return reproduction

    monkeypatch.setattr(rp, "reproduce", fake)
    result = CliRunner().invoke(app, ["reproduce", "--out", str(reproduction.out_dir)])
    assert result.exit_code == 0, result.output
    assert asked == [reproduction.out_dir]
    assert f"wrote {reproduction.report} and {len(reproduction.figures)} figures" in result.output
    assert CliRunner().invoke(app, ["reproduce", "--help"]).exit_code == 0


def _chromium(*arguments: str, profile: Path) -> subprocess.CompletedProcess:
    command = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={profile}", *arguments]
    return subprocess.run(command, capture_output=True, text=True, timeout=180, check=False)


#: Added to a copy of the report for the browser test only: lists each image's natural size once loaded.
IMAGE_PROBE = """<script>window.addEventListener("load", function () {
  var out = document.createElement("pre"); out.id = "image-probe";
  out.textContent = JSON.stringify(Array.prototype.map.call(document.images, function (image) {
    return [image.complete, image.naturalWidth, image.naturalHeight]; }));
  document.body.appendChild(out); });</script>"""


def test_a_real_browser_renders_the_report(reproduction, tmp_path):
    """Catches a report a browser cannot show (broken embedding, missing images). Under CI (CI=true) a
    missing Chromium is a failure, not a skip: .ci/run installs it, so its absence there is a broken step."""
    if not CHROMIUM.exists():
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but chromium is not installed (.ci/run installs it: apt-get install chromium)")
        pytest.skip("chromium is not installed: apt-get install chromium")
    report = reproduction.report
    screenshot = tmp_path / "report.png"
    shot = _chromium(f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--screenshot={screenshot}", report.as_uri(),
                     profile=tmp_path / "profile-screenshot")
    assert shot.returncode == 0 and screenshot.is_file(), shot.stderr[-2000:]
    png = screenshot.read_bytes()
    assert _png_size(png) == WINDOW
    pixels = matplotlib.image.imread(screenshot)[..., :3]
    background = pixels[-1, -1]
    assert np.mean(np.any(np.abs(pixels - background) > 0.05, axis=-1)) > 0.05  # not a blank page
    assert pixels.std() > 0.05

    probed = tmp_path / "probed.html"
    probed.write_text(report.read_text(encoding="utf-8").replace("</body>", IMAGE_PROBE + "</body>"),
                      encoding="utf-8")
    dump = _chromium("--virtual-time-budget=10000", "--dump-dom", probed.as_uri(), profile=tmp_path / "profile-dom")
    assert dump.returncode == 0, dump.stderr[-2000:]
    for section in SECTIONS:
        assert f'id="{section}"' in dump.stdout
    start = dump.stdout.index('<pre id="image-probe">') + len('<pre id="image-probe">')
    loaded = json.loads(dump.stdout[start:dump.stdout.index("</pre>", start)])
    expected = [_png_size(path.read_bytes()) for path in reproduction.figures]
    assert [(width, height) for _, width, height in loaded] == expected
    assert all(complete for complete, _, _ in loaded)


@pytest.fixture(scope="module")
def line_flights():
    """Only the line missions (fig. 15), both variants: cheaper than the whole reproduction."""
    flights, failures = rp.fly_experiments(("line",))
    assert not failures
    return flights


def test_fig15_east_axis_points_down_in_both_panels(line_flights):
    """Fig. 15 turns the map (north right, east down): each of its two shared-y panels must show the y
    (east) axis inverted. Catches the mirrored plot where each panel inverted the shared axis once and
    the two inversions cancelled."""
    figure = rp.line_plan_figure(line_flights)
    panels = [axis for axis in figure.axes if axis.get_xlabel() == "north x (m)"]
    assert len(panels) == 2
    for axis in panels:
        assert axis.yaxis_inverted(), axis.get_title()
        bottom, top = axis.get_ylim()
        assert bottom > top  # drawn the same way: east grows downwards
    # the line y = 50 m of the mission file sits where the east axis puts 50 m
    line = next(line for line in panels[0].get_lines() if line.get_label() == "the line")
    assert set(np.round(line.get_ydata(), 6)) == {50.0}


def test_north_up_plan_views_are_not_inverted(line_flights):
    """A north-up plan view (east right, north up) must not invert its y axis, even on shared axes."""
    figure = rp.Figure()
    axes = figure.subplots(1, 2, sharex=True, sharey=True)
    for axis in axes:
        rp._setup_plan(axis, False, "north up", "box")
    assert not any(axis.yaxis_inverted() for axis in axes)
    turned = rp.Figure().subplots(1, 3, sharey=True)
    for axis in turned:
        rp._setup_plan(axis, True, "turned", "box")
    assert all(axis.yaxis_inverted() for axis in turned)  # an odd number of shared panels as well


class _FullDisk:
    """A file whose every write fails as on a full disk."""

    def __init__(self, file) -> None:
        self.file = file

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.file.close()

    def write(self, data) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_reproduce_on_a_full_disk_exits_1_naming_the_file_and_leaves_no_report(reproduction, tmp_path, monkeypatch):
    """Catches the ENOSPC traceback of `maresim reproduce`, a report.html left beside missing figures, and
    stray temporary files."""
    real_fdopen = os.fdopen
    monkeypatch.setattr(rp, "fly_experiments", lambda: (reproduction.flights, []))
    monkeypatch.setattr(os, "fdopen", lambda fd, *args, **kwargs: _FullDisk(real_fdopen(fd, *args, **kwargs)))
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("the previous report")
    result = CliRunner().invoke(app, ["reproduce", "--out", str(out)])
    assert result.exit_code == 1, result.output
    first = rp.EXPERIMENTS[0].figures[0][0]
    assert result.stderr == f"maresim: could not write {out / first}: No space left on device\n"
    assert os.listdir(out) == [".maresim.lock"]
