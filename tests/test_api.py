"""The public Python API (docs/api.md): load_mission, fly, the result's log, summary and save; gains
overrides from fly(), a mission's [gains], `maresim run --gains` and a dispersion; the version; the
optional Dask extra."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.errors import InputError

ROOT = Path(__file__).parents[1]
LINE = ROOT / "missions" / "paper" / "line.toml"
GAINS_FILE = ROOT / "src" / "maresim" / "model" / "data" / "mares.gains.toml"
runner = CliRunner()


def line_data(**changes) -> dict:
    """The line mission as tomllib reads it, with top-level entries changed."""
    data = tomllib.loads(LINE.read_text())
    return {**data, **changes}


def late_offset(result, window: float = 200.0) -> float:
    """Mean distance (m) from the line y = 50 m of the mission file over the last ``window`` seconds,
    from the logged positions (not from the code's cross-track figure)."""
    log = result.log
    late = log[log.t > log.t.iloc[-1] - window]
    return float((late.y - 50.0).abs().mean())


@pytest.fixture(scope="module")
def flown():
    return maresim.fly(maresim.load_mission(LINE))


# --- the documentation ----------------------------------------------------------------------------


def test_every_python_example_of_docs_api_runs_in_order(tmp_path, monkeypatch):
    """docs/api.md cannot lie: its python blocks run in order (from a folder with missions/) and their
    asserts hold; a renamed attribute, a changed message or a wrong figure there fails here."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "api.md").read_text(), re.S)
    assert len(blocks) >= 4
    (tmp_path / "missions").symlink_to(ROOT / "missions")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "docs/api.md", "exec"), namespace)
    assert (tmp_path / "runs" / "x" / "summary.json").is_file()


def test_the_readme_points_to_the_api_page():
    """The README's Python API section exists and links docs/api.md (catches a README left behind)."""
    text = (ROOT / "README.md").read_text()
    assert "## Python API" in text and "docs/api.md" in text and "maresim.fly(" in text


# --- the result -------------------------------------------------------------------------------------


def test_every_log_column_has_a_unit():
    """The units table covers exactly the log's columns, the measured and the wave ones included (a column added
    without a unit, or a unit left for a column that is gone, fails), with the SI units of the README for a sample of
    them."""
    from maresim.sim.closed_loop import LOG_COLUMNS, MEASURED_COLUMNS, WAVE_COLUMNS
    from maresim.sim.log_units import LOG_UNITS

    assert sorted(LOG_UNITS) == sorted(LOG_COLUMNS + MEASURED_COLUMNS + WAVE_COLUMNS)
    assert {name: LOG_UNITS[name] for name in WAVE_COLUMNS} == {"wave_u": "m/s", "wave_v": "m/s", "wave_w": "m/s"}
    assert {name: LOG_UNITS[name] for name in ("t", "z", "psi", "u", "r", "f_port", "current_y", "sigma_x")} == {
        "t": "s", "z": "m", "psi": "rad", "u": "m/s", "r": "rad/s", "f_port": "N", "current_y": "m/s", "sigma_x": "m"}
    assert {name: LOG_UNITS[name] for name in ("z_meas", "theta_meas", "w_meas", "q_meas")} == {
        "z_meas": "m", "theta_meas": "rad", "w_meas": "m/s", "q_meas": "rad/s"}


def test_the_log_is_the_saved_parquet_with_labels_and_units(flown, saved_line):
    """r.log equals log.parquet as pandas reads it back (values, column order, categorical labels), has a
    unit for every column, and its categoricals hold the mission file's modes (a line leg held at depth).
    The folder is the session's saved_line (tests/conftest.py): the same file flown and saved once."""
    folder, _ = saved_line
    log = flown.log
    saved = pd.read_parquet(folder / "log.parquet")
    assert list(log.columns) == list(saved.columns)
    for name in log.columns:
        if isinstance(log[name].dtype, pd.CategoricalDtype):
            assert list(log[name].astype(str)) == list(saved[name].astype(str)), name
        else:
            np.testing.assert_array_equal(log[name].to_numpy(), saved[name].to_numpy(), err_msg=name)
    assert set(log.attrs["units"]) == set(log.columns)
    assert set(log.horizontal_mode) == {"line"} and set(log.vertical_mode) == {"depth"}
    assert "proximity" in set(log.guidance_phase) and isinstance(log.guidance_phase.dtype, pd.CategoricalDtype)
    assert log.t.iloc[1] - log.t.iloc[0] == pytest.approx(0.01)  # the gains file's control period


def test_save_writes_what_maresim_run_writes(flown, saved_line, tmp_path):
    """r.save(folder) writes the same files as `maresim run` of the same mission, with the same log and
    summary bytes; r.summary is summary.json without the folder's complete and files; status agrees. The
    saved folder is the session's saved_line (tests/conftest.py): the same file flown and saved once."""
    api, _ = saved_line
    result = runner.invoke(app, ["run", str(LINE), "--out", str(tmp_path / "cli")])
    assert result.exit_code == 0, result.output
    api_files = sorted(p.name for p in api.iterdir() if not p.name.startswith("."))
    cli_files = sorted(p.name for p in (tmp_path / "cli").iterdir() if not p.name.startswith("."))
    assert api_files == cli_files and len(api_files) == 11  # the mission as flown and its 2 inputs, 6 figures
    parts = sorted(p.name for p in (tmp_path / "cli" / "log.parquet").iterdir())
    assert parts == sorted(p.name for p in (api / "log.parquet").iterdir()) and parts
    for name in ("summary.json", *(f"log.parquet/{part}" for part in parts)):
        assert (api / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    saved = json.loads((api / "summary.json").read_text())
    assert saved.pop("complete") is True
    assert sorted(saved.pop("files")) == [name for name in api_files if name != "summary.json"]
    assert saved.pop("log")["rows"] == len(flown.log)  # the record of the folder's log (maresim.flight.log_parts)
    assert saved == flown.summary
    assert flown.status == saved["status"] == "completed" and flown.message is None
    assert [leg.name for leg in flown.legs] == [leg["name"] for leg in line_data()["legs"]]


def test_without_plots_a_run_writes_every_file_but_the_figures_the_same(flown, saved_line, tmp_path, monkeypatch):
    """`maresim run --no-plots` and r.save(folder, plots=False) write the saved_line folder (the same file,
    saved with its figures) without its figures: the same other files, byte for byte (the log's parts, the
    mission as flown and its inputs), and the same summary.json but for its list of files, which names no
    figure; the command starts no figure worker. Planted bugs seen failing: the flag not passed on (the figures
    written); the worker started all the same."""
    from maresim import cli
    from maresim.report.mission_figures import FIGURE_NAMES

    api, _ = saved_line
    monkeypatch.setattr(cli, "_figure_worker_start_method", lambda threads: pytest.fail("a figure worker started"))
    result = runner.invoke(app, ["run", str(LINE), "--no-plots", "--out", str(tmp_path / "cli")])
    assert result.exit_code == 0, result.output
    flown.save(tmp_path / "save", plots=False)
    kept = sorted(p.relative_to(api).as_posix() for p in api.rglob("*") if p.is_file()
                  and not p.name.startswith(".") and p.name not in FIGURE_NAMES)
    drawn = sorted(p.name for p in api.iterdir() if p.name in FIGURE_NAMES)
    assert len(drawn) == 6 and "summary.json" in kept and any(name.startswith("log.parquet/") for name in kept)
    expected = json.loads((api / "summary.json").read_text())
    expected["files"] = [name for name in expected["files"] if name not in FIGURE_NAMES]
    for folder in (tmp_path / "cli", tmp_path / "save"):
        written = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()
                         and not p.name.startswith("."))
        assert written == kept, folder
        for name in kept:
            if name != "summary.json":
                assert (folder / name).read_bytes() == (api / name).read_bytes(), (folder, name)
        assert json.loads((folder / "summary.json").read_text()) == expected, folder


FLIP = """name = "flip"
seed = 1
max_time = 30.0

[start]
position = [0.0, 0.0, 5.0]
attitude_deg = [0.0, 80.0, 0.0]

[[legs]]
name = "up"
vertical = { mode = "velocity", w = 0.0, q = 1.0 }
"""


def test_a_run_the_integrator_stops_keeps_a_partial_result_that_saves_like_the_command(tmp_path):
    """Pitching up at 1 rad/s from 80 deg reaches the 89 deg margin within a second: SimulationError,
    whose partial is a FlightResult ('failed', the log up to then) that saves what `maresim run` keeps
    (log and summary.json with complete false, no figures)."""
    from maresim.errors import SimulationError

    mission = tmp_path / "flip.toml"
    mission.write_text(FLIP)
    with pytest.raises(SimulationError) as caught:
        maresim.fly(mission)
    partial = caught.value.partial
    assert isinstance(partial, maresim.FlightResult) and partial.status == "failed"
    assert 0.0 < partial.log.t.iloc[-1] < 1.0 and np.degrees(partial.log.theta.iloc[-1]) > 85.0
    partial.save(tmp_path / "api")
    result = runner.invoke(app, ["run", str(mission), "--out", str(tmp_path / "cli")])
    assert result.exit_code == 1
    names = [sorted(p.name for p in (tmp_path / side).iterdir() if not p.name.startswith(".")) for side in ("api", "cli")]
    assert names[0] == names[1] == ["log.parquet", "mission.toml", "summary.json", "vehicle.gains.toml",
                                    "vehicle.toml"]
    assert json.loads((tmp_path / "api" / "summary.json").read_text())["complete"] is False


def test_load_mission_takes_a_dict_with_the_files_validation():
    """A dict is checked like the file: the same problems for the same mistake; anything else is refused."""
    with pytest.raises(InputError) as from_dict:
        maresim.load_mission(line_data(max_time=-1.0))
    assert from_dict.value.problems == ["max_time = -1.0: must be > 0"]
    with pytest.raises(InputError) as neither:
        maresim.load_mission(3)
    assert neither.value.problems == ["mission = 3: must be the path of a mission file, a shipped mission's name or a "
                                      "dict with its structure"]


def test_a_seed_override_is_the_mission_with_that_seed():
    """fly(seed=3) flies what the file with seed = 3 flies (on acoustic fixes, where the seed matters),
    and not what seed 1 flies; an invalid seed is refused naming `seed`."""
    data = line_data(max_time=60.0, positioning={})
    overridden = maresim.fly(data, seed=3)
    written = maresim.fly(line_data(max_time=60.0, positioning={}, seed=3))
    original = maresim.fly(data)
    assert overridden.mission.mission.seed == 3 and overridden.summary == written.summary
    pd.testing.assert_frame_equal(overridden.log, written.log)
    assert not np.array_equal(overridden.log.fix_x.to_numpy(), original.log.fix_x.to_numpy(), equal_nan=True)
    with pytest.raises(InputError) as caught:
        maresim.fly(data, seed=-1)
    assert caught.value.problems == ["seed = -1: must be >= 0"]


# --- gains overrides --------------------------------------------------------------------------------


def test_a_gains_override_changes_the_flight(flown):
    """Without cross-track feedback (K_pd = K_id = 0) the vehicle stays off the line it converges onto
    with the file's gains; the file's own value as an override flies the very same log."""
    assert late_offset(flown) < 0.01
    slack = maresim.fly(flown.mission, gains={"line": {"K_pd": 0.0, "K_id": 0.0}})
    assert late_offset(slack) > 1.0
    assert slack.mission.gains.line.K_pd == 0.0 and slack.mission.gains.line.K_psi == flown.mission.gains.line.K_psi
    file_value = tomllib.loads(GAINS_FILE.read_text())["line"]["K_pd"]
    same = maresim.fly(flown.mission, gains={"line": {"K_pd": file_value}})
    pd.testing.assert_frame_equal(same.log, flown.log)


def test_the_mission_table_the_cli_file_and_fly_give_the_same_override(tmp_path):
    """[gains] in a mission, `maresim run --gains FILE` and fly(gains=...) fly the same log; fly's gains
    are layered over the mission's (fly's value wins a key given in both, the mission's other keys stay)."""
    override = {"line": {"K_pd": 0.3}}
    by_fly = maresim.fly(line_data(max_time=120.0), gains=override)
    by_table = maresim.fly(line_data(max_time=120.0, gains=override))
    pd.testing.assert_frame_equal(by_fly.log, by_table.log)
    mission = tmp_path / "short.toml"
    mission.write_text(LINE.read_text().replace("max_time = 1000.0", "max_time = 120.0"))
    gains = tmp_path / "gains.toml"
    gains.write_text("[line]\nK_pd = 0.3\n")
    result = runner.invoke(app, ["run", str(mission), "--gains", str(gains), "--out", str(tmp_path / "out"),
                                 "--no-plots"])
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(pd.read_parquet(tmp_path / "out" / "log.parquet").y.to_numpy(),
                                  by_fly.log.y.to_numpy())
    layered = maresim.fly(line_data(max_time=1.0, gains={"line": {"K_id": 0.0, "K_pd": 0.2}}), gains=override)
    assert (layered.mission.gains.line.K_pd, layered.mission.gains.line.K_id) == (0.3, 0.0)


GAINS_SECTIONS = ", ".join(tomllib.loads(GAINS_FILE.read_text()))


@pytest.mark.parametrize("gains, problem", [
    ({"line": {"K_pd": -0.2}}, "gains.line.K_pd = -0.2: must be >= 0"),
    ({"line": {"K_pd": "big"}}, "gains.line.K_pd = 'big': must be a number"),
    ({"lin": {"K_pd": 0.2}}, f"gains.lin: unknown key (allowed here: {GAINS_SECTIONS})"),
    ({"line": {"Kpd": 0.2}}, "gains.line.Kpd: unknown key (allowed here: reference_speed, K_psi, K_pd, K_id, "
                             "max_integral_term, proximity_distance, approach_distance)"),
    ({"line": 0.2}, "gains.line = 0.2: must be a table"),
    ({"line": {"approach_distance": 4.0}},
     "gains.line.approach_distance = 4.0: must exceed line.proximity_distance = 5.0 (hysteresis)"),
    ({"heading": {"K_psi": 1000.0}}, "gains.heading.K_psi = 1000.0: must be at most 1 / loop.control_period = 100 "
                                     "1/s (a larger gain removes more than the whole error in one control period)"),
    ({"loop": {"control_period": 0.015}}, "gains.loop.control_period = 0.015: must be a whole number of plant steps "
                                          "of 0.01 s (or shorter than one step)"),
])
def test_an_invalid_gains_override_is_refused_with_its_key(gains, problem, tmp_path):
    """A bad override is refused before flying, naming gains.<section>.<key>, the value and the rule
    (from fly(), from a mission's [gains] via `maresim validate`, exit 2); nothing is silently kept."""
    with pytest.raises(InputError) as caught:
        maresim.fly(LINE, gains=gains)
    assert caught.value.problems == [problem]
    mission = tmp_path / "bad.toml"
    table = "\n".join(f"{key} = {json.dumps(value)}" for key, value in next(iter(gains.values())).items()) \
        if isinstance(next(iter(gains.values())), dict) else None
    if table is not None:
        mission.write_text(LINE.read_text().replace("[[legs]]", f"[gains.{next(iter(gains))}]\n{table}\n\n[[legs]]"))
        result = runner.invoke(app, ["validate", str(mission)])
        assert result.exit_code == 2 and f"maresim: {mission}: {problem}" in result.output


def test_fly_refuses_gains_that_are_not_a_table():
    """gains must be a table of sections: a list is refused with a one-line message, not a traceback."""
    with pytest.raises(InputError) as caught:
        maresim.fly(LINE, gains=[0.2])
    assert caught.value.problems == ["gains = [0.2]: must be a table of sections of the gains file, "
                                     "such as {'line': {'K_pd': 0.2}}"]


def test_run_with_a_bad_gains_file_exits_2_in_one_line(tmp_path):
    """`maresim run --gains` with a bad override or a missing file: exit 2, one line naming the key or file;
    with --sweep-run it is refused (it would be silently ignored)."""
    gains = tmp_path / "gains.toml"
    gains.write_text("[line]\nK_pd = -1\n")
    result = runner.invoke(app, ["run", str(LINE), "--gains", str(gains), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert result.output.strip() == f"maresim: {LINE} with the gains of {gains}: gains.line.K_pd = -1: must be >= 0"
    result = runner.invoke(app, ["run", str(LINE), "--gains", str(tmp_path / "none.toml")])
    assert result.exit_code == 2 and result.output.strip() == f"maresim: {tmp_path / 'none.toml'}: file not found"
    result = runner.invoke(app, ["run", str(LINE), "--gains", str(gains), "--sweep-run", "0", "--runs", "1"])
    assert result.exit_code == 2 and "--gains does not combine with --sweep-run" in result.output
    assert not (tmp_path / "out").exists()


def test_a_dispersion_scales_the_gains_the_mission_flies():
    """"gains.<section>.<key>" is a relative factor on the gains file's value (or the mission's [gains]
    override of it); a factor a gain that must stay > 0 cannot take, the control period and a
    vector are refused with the path."""
    from maresim.campaign.dispersion import apply, dispersion_from_dict

    file_value = tomllib.loads(GAINS_FILE.read_text())["line"]["K_pd"]
    loaded = maresim.load_mission(LINE)
    assert apply(loaded, {"gains.line.K_pd": 2.0}).gains.line.K_pd == pytest.approx(2.0 * file_value)
    overridden = maresim.load_mission(line_data(gains={"line": {"K_pd": 0.2}}))
    assert apply(overridden, {"gains.line.K_pd": 1.5}).gains.line.K_pd == pytest.approx(0.3)
    uniform = {"distribution": "uniform", "low": 0.0, "high": 1.5}
    dispersion_from_dict({"parameters": {"gains.line.K_pd": uniform}}, source="d")  # K_pd may be 0
    for path, problem in [
        ("gains.line.K_psi", "parameters.gains.line.K_psi.low = 0.0: must be in (0, inf), the allowed range of "
                             "gains.line.K_psi (a relative factor on a value that must stay positive)"),
        ("gains.loop.control_period", "parameters.gains.loop.control_period: cannot be dispersed (the control "
                                      "period is not a gain: it sets the ticks and must be a whole number of plant "
                                      "steps)"),
        ("gains.depth_backstepping.delta", "parameters.gains.depth_backstepping.delta: 'delta' is not a gain the "
                                           "dispersion can scale (allowed in gains.depth_backstepping: k_e, "
                                           "k_alpha2, max_error_z, max_error_theta)"),
    ]:
        with pytest.raises(InputError) as caught:
            dispersion_from_dict({"parameters": {path: uniform}}, source="d")
        assert caught.value.problems == [problem]
    with pytest.raises(InputError) as caught:
        apply(loaded, {"gains.line.proximity_distance": 2.0})
    assert caught.value.problems == ["with gains.line.proximity_distance = 2.0: gains.line.approach_distance = 8.0: "
                                     "must exceed line.proximity_distance = 10.0 (hysteresis)"]


# --- packaging ----------------------------------------------------------------------------------------


def test_the_version_is_pyprojects():
    """maresim.__version__ and `maresim --version` give pyproject.toml's version."""
    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert maresim.__version__ == expected
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output == f"maresim {expected}\n"


def test_py_typed_is_shipped_and_extras_are_declared():
    """py.typed is in the package and its package data; pandas is a dependency; Dask is the extra `dask`,
    scipy the extra `identify` and a test dependency; `all` gathers every adapter's extra; `make test` installs every extra (the test
    one and `all`) and reinstalls when pyproject.toml changes."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert (ROOT / "src" / "maresim" / "py.typed").is_file()
    assert "py.typed" in project["tool"]["setuptools"]["package-data"]["maresim"]
    names = [re.split(r"[<>=\[ ]", requirement)[0] for requirement in project["project"]["dependencies"]]
    assert "pandas" in names and "scipy" not in names and "dask" not in names
    extras = project["project"]["optional-dependencies"]
    assert any(r.startswith("dask[distributed]") for r in extras["dask"]) and any(r.startswith("scipy") for r in extras["test"])
    assert any(r.startswith("scipy") for r in extras["identify"])
    makefile = (ROOT / "Makefile").read_text()
    (installed,) = re.findall(r'pip install --quiet -e "\.\[([\w,]+)\]"', makefile)
    (gathered,) = extras["all"]
    assert set(re.fullmatch(r"maresim\[([\w,]+)\]", gathered).group(1).split(",")) == set(extras) - {"all", "test"}
    assert set(installed.split(",")) == {"test", "all"}
    assert re.search(r"^\$\(STAMP\): pyproject\.toml$", makefile, re.M)


def test_no_module_needs_dask_or_scipy_to_import():
    """Every maresim module imports with the optional libraries unavailable (dask, distributed, scipy, and the
    adapters' gymnasium, python-control, mcap and foxglove), but the adapters themselves, which then refuse
    with the pip command of their extra. Planted bug it catches: a core module importing scipy."""
    code = (
        "import sys, pkgutil, importlib\n"
        "for name in ('dask', 'distributed', 'scipy', 'gymnasium', 'control', 'mcap', 'foxglove',\n"
        "             'mcap_protobuf'): sys.modules[name] = None\n"
        "import maresim\n"
        "for module in pkgutil.walk_packages(maresim.__path__, 'maresim.', onerror=lambda name: None):\n"
        "    try:\n"
        "        importlib.import_module(module.name)\n"
        "    except ImportError as error:\n"
        "        adapter = module.name in ('maresim.linear', 'maresim.envs') or module.name.startswith('maresim.envs.')\n"
        "        assert adapter and 'pip install \"maresim[' in str(error), (module.name, error)\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert done.returncode == 0 and done.stdout == "ok\n", done.stderr


def test_a_sweep_on_dask_without_dask_exits_2_in_one_line(tmp_path, monkeypatch):
    """--scheduler without the dask extra: one line naming the option and the install command, exit 2,
    before anything flies or the folder is made."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    result = runner.invoke(app, ["sweep", str(LINE), "--runs", "1", "--scheduler", "local",
                                 "--out", str(tmp_path / "sweep")])
    assert result.exit_code == 2
    assert result.output.strip() == ("maresim: sweep: scheduler = 'local': needs Dask, which is not installed: "
                                      "pip install 'maresim[dask]'")
    assert not (tmp_path / "sweep").exists()
