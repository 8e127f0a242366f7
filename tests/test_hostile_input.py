"""Hostile and absurd input files are refused with one line, before anything is parsed, allocated or flown.

The reader of every TOML file (mission, vehicle, gains, dispersion) refuses what is not a small regular
file or nests too deep without parsing it; a mission is refused when the memory its run would allocate
passes the limit, and when its lists are too long. The limits are those of docs/limits.md.
"""

from __future__ import annotations

import os
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from maresim.cli import app
from maresim.errors import InputError
from maresim.mission import load_mission, mission_from_dict
from maresim.mission import loading
from maresim.mission.loading import memory_needed, validate_mission
from maresim.sensing.draws import draw_sensors, tick_count
from maresim.sensing.table import Sample
from maresim.flight.mission_run import current_profile, fly
from maresim.validation import MAX_FILE_BYTES, MAX_NESTING, read_toml

ROOT = Path(__file__).parents[1]
FIXTURES = Path(__file__).parent / "fixtures/missions"
TOUR_TEXT = (FIXTURES / "valid_tour.toml").read_text()
FAULTS_TEXT = (FIXTURES / "valid_faults.toml").read_text()
DATA = ROOT / "src/maresim/model/data"
LIMIT_TEXT = f"at most {MAX_NESTING} levels of tables, arrays and dotted keys are accepted (see docs/limits.md)"

runner = CliRunner()


def written(folder: Path, text: str, name: str = "m.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def refusal(path: Path, kind: str = "TOML file") -> str:
    with pytest.raises(InputError) as caught:
        read_toml(path, kind=kind)
    return str(caught.value)


@pytest.fixture
def no_parsing(monkeypatch):
    """Make any call of the TOML parser fail the test: the file must be refused before it is parsed."""
    def parse(*args, **kwargs):
        raise AssertionError("tomllib parsed a file that should have been refused before parsing")

    monkeypatch.setattr(tomllib, "loads", parse)


# --- nesting ---------------------------------------------------------------------------------------

DEEP = 100_000
DEEP_FILES = [
    ("arrays", "x = " + "[" * DEEP + "]" * DEEP, f"arrays or tables are nested {DEEP:,} deep (line 1)"),
    ("inline_tables", "x = " + "{a = " * DEEP + "1" + "}" * DEEP, f"arrays or tables are nested {DEEP:,} deep (line 1)"),
    ("dotted_key", ".".join(["a"] * DEEP) + " = 1", f"a key has {DEEP:,} dotted parts"),
    ("table_header", "[" + " . ".join(["a"] * DEEP) + "]", f"a key has {DEEP:,} dotted parts"),
]


@pytest.mark.parametrize("case, text, message", DEEP_FILES, ids=[case[0] for case in DEEP_FILES])
def test_deep_nesting_is_refused_before_parsing(tmp_path, no_parsing, case, text, message):
    """Each of these gave a RecursionError; the dotted key and the header took 60 s and 8 GB (and 33 s)
    inside tomllib, which is quadratic in the parts of a key. The scan refuses them without parsing."""
    path = written(tmp_path, text)
    assert refusal(path) == f"{path}: {message}: {LIMIT_TEXT}"


def nested_array(depth: int) -> str:
    return "x = " + "[" * depth + "1" + "]" * depth + "\n"


def list_depth(value) -> int:
    depth = 0
    while isinstance(value, list):
        value, depth = value[0], depth + 1
    return depth


def test_nesting_up_to_the_limit_is_read_and_one_more_is_refused(tmp_path):
    """The boundary: 64 levels of arrays read as 64 nested lists; 65 are refused on the line they reach 65."""
    assert list_depth(read_toml(written(tmp_path, nested_array(MAX_NESTING)))["x"]) == MAX_NESTING
    path = written(tmp_path, "# a comment\n" + nested_array(MAX_NESTING + 1))
    assert refusal(path) == f"{path}: arrays or tables are nested {MAX_NESTING + 1} deep (line 2): {LIMIT_TEXT}"
    key = ".".join(f"k{i}" for i in range(MAX_NESTING))
    assert read_toml(written(tmp_path, f"{key} = 1\n"))["k0"]["k1"]["k2"] is not None
    path = written(tmp_path, f"{key}.k = 1\n")
    assert refusal(path) == f"{path}: a key has {MAX_NESTING + 1} dotted parts: {LIMIT_TEXT}"


def test_brackets_and_dots_in_strings_and_comments_do_not_count(tmp_path):
    """Only structure counts: a string of 200 brackets, a multi-line string, a quoted dotted key and a
    comment full of brackets are read as they are."""
    deep_text = "[" * 200 + "." * 200
    text = (f'a = "{deep_text}"\nb = \'{deep_text}\'\nc = """\n{deep_text}\n"quoted" ""\n"""\n'
            f"d = '''{deep_text}'''\n\"{'.'.join(['e'] * 100)}\" = 1  # {deep_text}\nf = [1.5, 2.5, [3.5]]\n")
    data = read_toml(written(tmp_path, text))
    assert data["a"] == data["b"] == data["d"] == deep_text
    assert data["c"] == f"{deep_text}\n\"quoted\" \"\"\n"
    assert data[".".join(["e"] * 100)] == 1 and data["f"] == [1.5, 2.5, [3.5]]


def test_nesting_built_from_headers_keys_and_arrays_together_is_refused_after_parsing(tmp_path):
    """30 header parts, 30 key parts and 10 arrays: each below the limit, together 70 levels deep."""
    header = ".".join(f"h{i}" for i in range(30))
    key = ".".join(f"k{i}" for i in range(30))
    path = written(tmp_path, f"[{header}]\n{key} = {'[' * 10}1{']' * 10}\n")
    assert refusal(path) == f"{path}: tables and arrays are nested more than {MAX_NESTING} deep: {LIMIT_TEXT}"


def test_a_recursion_error_of_the_parser_is_a_one_line_refusal(tmp_path, monkeypatch):
    """Should the scan ever miss a case, the parser's RecursionError must not escape as a traceback."""
    def recurse(*args, **kwargs):
        raise RecursionError("maximum recursion depth exceeded")

    monkeypatch.setattr(tomllib, "loads", recurse)
    path = written(tmp_path, "x = 1\n")
    assert refusal(path) == f"{path}: nesting too deep to read: {LIMIT_TEXT}"


# --- what is read at all ---------------------------------------------------------------------------


def test_a_file_above_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = written(tmp_path, "# " + "x" * MAX_FILE_BYTES + "\n")
    size = path.stat().st_size
    monkeypatch.setattr(os, "read", lambda *args: pytest.fail("the file was read"))
    assert refusal(path, kind="mission file") == (
        f"{path}: is {size:,} bytes: a mission file may be at most 1,048,576 bytes (1 MiB; see docs/limits.md)")


def test_a_file_that_reports_no_size_is_read_only_up_to_the_limit(tmp_path, monkeypatch):
    """Files of /proc report a size of 0; the reader must stop one byte past the limit, not read on."""
    path = written(tmp_path, "# " + "x" * (3 * MAX_FILE_BYTES) + "\n")
    real_fstat, real_read, taken = os.fstat, os.read, []

    def fstat(handle):
        info = real_fstat(handle)
        return os.stat_result((info.st_mode, info.st_ino, info.st_dev, info.st_nlink, info.st_uid, info.st_gid, 0,
                               info.st_atime, info.st_mtime, info.st_ctime))

    def read(handle, count):
        chunk = real_read(handle, count)
        taken.append(len(chunk))
        return chunk

    monkeypatch.setattr(os, "fstat", fstat)
    monkeypatch.setattr(os, "read", read)
    assert refusal(path) == (f"{path}: is more than 1,048,576 bytes: a TOML file may be at most 1,048,576 bytes "
                             f"(1 MiB; see docs/limits.md)")
    assert sum(taken) == MAX_FILE_BYTES + 1


def test_a_file_at_the_size_limit_is_read(tmp_path):
    path = written(tmp_path, "x = 1\n# " + "x" * (MAX_FILE_BYTES - 9) + "\n")
    assert path.stat().st_size == MAX_FILE_BYTES
    assert read_toml(path) == {"x": 1}


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    """Opening a FIFO for reading blocks until someone writes; the reader opens it without blocking."""
    fifo = tmp_path / "mission.toml"
    os.mkfifo(fifo)
    outcome = []
    reader = threading.Thread(target=lambda: outcome.append(refusal(fifo, kind="mission file")), daemon=True)
    reader.start()
    reader.join(timeout=30)  # only so that a regression fails instead of hanging the suite
    if reader.is_alive():  # unblock the reader
        with open(fifo, "w"):
            pass
        pytest.fail("reading a FIFO blocked")
    assert outcome == [f"{fifo}: is a named pipe (FIFO): a mission file must be a regular file"]


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_device_is_refused_before_it_is_read(monkeypatch):
    """/dev/zero as a mission read until memory ran out."""
    monkeypatch.setattr(os, "read", lambda *args: pytest.fail("the device was read"))
    assert refusal(Path("/dev/zero"), kind="vehicle file") == (
        "/dev/zero: is a character device: a vehicle file must be a regular file")


def test_symbolic_link_loops_and_dangling_links_are_named(tmp_path):
    """A loop raised OSError (errno ELOOP) with a traceback."""
    (tmp_path / "a.toml").symlink_to(tmp_path / "b.toml")
    (tmp_path / "b.toml").symlink_to(tmp_path / "a.toml")
    (tmp_path / "gone.toml").symlink_to(tmp_path / "nowhere.toml")
    assert refusal(tmp_path / "a.toml") == f"{tmp_path / 'a.toml'}: is a symbolic link loop (following it never reaches a file)"
    assert refusal(tmp_path / "gone.toml") == (
        f"{tmp_path / 'gone.toml'}: is a symbolic link to a missing file ({tmp_path / 'nowhere.toml'})")


GAINS = (DATA / "mares.gains.toml").read_text()


def test_hostile_files_named_in_a_mission_are_refused_with_the_key(tmp_path):
    """A vehicle that is a link loop: load_mission names the key and the reason (it used to say "no such file")."""
    (tmp_path / "v.toml").symlink_to(tmp_path / "v.toml")
    (tmp_path / "v.gains.toml").write_text(GAINS)
    path = written(tmp_path, TOUR_TEXT.replace('vehicle = "mares"', 'vehicle = "v.toml"'))
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        f"vehicle = 'v.toml': the vehicle file {tmp_path / 'v.toml'} is invalid: is a symbolic link loop (following "
        f"it never reaches a file)"]


def test_validate_exits_2_on_a_device():
    """(A FIFO is left to the test above, which cannot hang when the reader blocks.)"""
    result = runner.invoke(app, ["validate", "/dev/null"])
    assert result.exit_code == 2
    assert result.stderr == "maresim: /dev/null: is a character device: a mission file must be a regular file\n"


# --- text -------------------------------------------------------------------------------------------


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    """Windows editors write one; tomllib's message for it was "Invalid statement (at line 1, column 1)"."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + TOUR_TEXT.encode())
    assert load_mission(path).mission == load_mission(FIXTURES / "valid_tour.toml").mission


def test_text_that_is_not_utf8_names_the_byte_and_its_line(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "x"\nvehicle = "caf\xe9"\n'.encode("latin-1"))
    assert refusal(path) == f"{path}: not valid TOML: the file is not UTF-8 text (byte 0xe9 on line 2)"


def test_a_duplicated_key_is_named_with_its_table_and_line(tmp_path):
    """tomllib says only "Cannot overwrite a value (at line 25, column 35)", the end of the second value."""
    text = TOUR_TEXT.replace('name = "line"\n', 'name = "line"\nname = [\n  "again",\n]\n', 1)
    line = text.splitlines().index("name = [") + 1
    path = written(tmp_path, text)
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert str(caught.value) == f"{path}: not valid TOML: the key 'name' is given twice in [[legs]] (line {line})"
    path = written(tmp_path, "seed = 1\nmax_time = 2\n'seed' = 3\n", name="top.toml")
    assert refusal(path) == f"{path}: not valid TOML: the key \"'seed'\" is given twice (line 3)"
    path = written(tmp_path, "[start]\nx = 1\n[start]\n", name="tables.toml")
    assert refusal(path) == f"{path}: not valid TOML: the table [start] is declared twice (at line 3, column 7)"


# --- memory, rates and lengths -----------------------------------------------------------------------


def tour_with(tmp_path, old: str, new: str, text: str = TOUR_TEXT) -> Path:
    assert old in text
    return written(tmp_path, text.replace(old, new, 1))


def problems_of(path: Path, **kwargs) -> list[str]:
    with pytest.raises(InputError) as caught:
        load_mission(path, **kwargs)
    return caught.value.problems


def test_a_mission_of_decades_is_refused_at_validation(tmp_path):
    """max_time = 1e9 asked numpy for 37 TiB and died with a traceback. A streamed run's memory no longer
    grows with max_time, so max_time has its own bound (30 days)."""
    path = tour_with(tmp_path, "max_time = 900.0", "max_time = 1e9")
    assert problems_of(path) == [
        "max_time = 1000000000.0: must be in (0, 2,592,000] s (30 days: 259 million ticks at 100 Hz, some 40 GB of "
        "log at every tick)"]


def test_the_largest_finite_max_time_is_refused_without_overflowing(tmp_path):
    path = tour_with(tmp_path, "max_time = 900.0", "max_time = 1.7e308")
    (problem,) = problems_of(path)
    assert problem.startswith("max_time = 1.7e+308: must be in (0, 2,592,000] s")


def test_the_memory_limit_comes_from_the_environment_or_the_argument(tmp_path, monkeypatch):
    """A 2.3-day mission reached 9.8 GB: it loads (streamed, `maresim run` holds a chunk), but flying it with
    the whole log in memory is refused at the default 4 GiB, and accepted when the limit is raised by the
    environment; the limit load_mission was given is the one the flight checks."""
    from maresim.flight.mission_run import fly
    from maresim.mission.loading import check_whole_log_memory

    path = tour_with(tmp_path, "max_time = 900.0", "max_time = 198720.0")
    with pytest.raises(InputError) as caught:
        fly(load_mission(path))
    (problem,) = caught.value.problems
    assert problem.startswith("max_time = 198720.0: flown in memory, the run would need 37.8 GiB of memory")
    assert problem.endswith("see docs/limits.md; or stream it to a folder: maresim run, maresim.api.run)")
    monkeypatch.setenv("MARESIM_MEMORY_LIMIT", "38GiB")
    check_whole_log_memory(load_mission(path))
    with pytest.raises(InputError):
        check_whole_log_memory(load_mission(path, memory_limit=4 * 1024 ** 3))
    monkeypatch.setenv("MARESIM_MEMORY_LIMIT", "lots")
    assert problems_of(path) == ["MARESIM_MEMORY_LIMIT = 'lots': must be a size > 0 in bytes, or with a unit B, "
                                 "KiB, MiB, GiB or TiB (for example 8GiB)"]


def test_the_estimate_is_what_the_run_allocates(tmp_path):
    """Against the arrays themselves: the samples of the fixes, of the instruments and of the velocity sensor in
    the samples table the draws return, the current profile, and the log of a run flown to max_time; the latency
    history counts (latency + 2) rows of 2 + 6 + 16 + 2 floats (maresim.sim.closed_loop: the true position, the
    largest estimator state, alpha_beta's, and covariance, the Kalman filter's, and the water velocity). Every part of the estimate is checked, none left out."""
    text = FAULTS_TEXT.replace("velocity = [0.1, 0.2, 0.0]", "velocity = [0.1, 0.2, 0.0]\nvariation = { "
                               "speed_sigma = 0.05, direction_sigma_deg = 10.0, time_constant = 60.0 }", 1)
    loaded = load_mission(written(tmp_path, text))
    mission = loaded.mission
    assert mission.current.variation is not None and mission.sensors.velocity.enabled
    drawn = draw_sensors(mission, mission.max_time, 0.01)
    profile = current_profile(mission, mission.max_time)
    rows = tick_count(mission.max_time, 0.01)
    actual = {  # the log, and 4 copies for the outputs (measured: maresim run peaked at 4.5-5.5 times the flight's)
        "the log": 5 * rows * len(fly(loaded).log.columns) * 8,
        "the instruments' noise": sum(drawn.of(name).nbytes for name in ("depth", "attitude", "rates")),
        "the varying current": profile.times.nbytes + profile.velocities.nbytes,
        "fixes": drawn.of("positioning").nbytes,
        "the estimator's latency history": (round(mission.positioning.latency / 0.01) + 2) * 26 * 8,
        "velocity samples": drawn.of("velocity").nbytes,
    }
    estimate = {next(name for name in actual if name in what): size
                for _, _, what, size in memory_needed(mission, 0.01, whole_log=True)}
    assert estimate == actual


def test_the_shipped_missions_need_little_memory():
    estimate = sum(size for *_, size in memory_needed(load_mission(ROOT / "src/maresim/missions/default.toml").mission,
                                                      0.01, whole_log=True))
    assert 200 * 2 ** 20 < estimate < 400 * 2 ** 20  # 1500 s: 150,001 rows of 51 columns, 5 times, and the fixes


@pytest.mark.parametrize("old, new, message", [
    ("rate_hz = 0.5 ", "rate_hz = 1e7 ",
     "positioning.rate_hz = 10000000.0: must be in (0, 100] Hz (at most one sample per control period of 0.01 s)"),
    ("rate_hz = 2.0", "rate_hz = 1e8",
     "sensors.velocity.rate_hz = 100000000.0: must be in (0, 100] Hz (at most one sample per control period of "
     "0.01 s)"),
    ("latency = 1.0 ", "latency = 1e9 ",
     "positioning.latency = 1000000000.0: must be < max_time = 600.0 s (no fix would arrive before the end)"),
], ids=["fix_rate", "dvl_rate", "latency"])
def test_sensor_rates_and_latency_are_bounded_by_the_run(tmp_path, old, new, message):
    """Each of these allocated its tables from the rate or the latency with no bound (1e7 Hz of fixes over
    600 s: 48 GB)."""
    assert problems_of(tour_with(tmp_path, old, new, FAULTS_TEXT)) == [message]


def test_the_latency_history_is_never_longer_than_the_run():
    """latency = 1e5 s on a 37 s flight sized the estimator's history by the latency: 2 GB for nothing,
    since no fix arrives after the end. The types alone admit such a mission; the draws cap it."""
    data = tomllib.loads(FAULTS_TEXT.replace("latency = 1.0 ", "latency = 1e5 ").replace("max_time = 600.0",
                                                                                          "max_time = 37.0"))
    mission = validate_mission(data, "test")
    drawn = draw_sensors(mission, mission.max_time, 0.01)
    assert drawn.latency_ticks == tick_count(37.0, 0.01) == 3701
    assert np.all(drawn.of("positioning")[:, Sample.ARRIVAL] > 3700)  # still after the last tick: none arrives


def test_a_mission_of_too_many_legs_is_refused_before_its_legs_are_checked(monkeypatch):
    """200,000 one-tick legs took 335 s, 96 % of it drawing the plots leg by leg."""
    data = tomllib.loads(TOUR_TEXT)
    data["legs"] = [data["legs"][0]] * 200_000
    data["positioning"] = {"outages": [[1.0, 2.0]] * 1_001}
    monkeypatch.setattr(loading, "validate_mission", lambda *args: pytest.fail("the legs were validated"))
    with pytest.raises(InputError) as caught:
        mission_from_dict(data, source="many", base_dir=None)
    assert caught.value.problems == [
        "legs: 200,000 entries; at most 1,000 are accepted (see docs/limits.md)",
        "positioning.outages: 1,001 entries; at most 1,000 are accepted (see docs/limits.md)",
    ]


def test_a_thousand_legs_are_accepted():
    data = tomllib.loads(TOUR_TEXT)
    data["legs"] = [{"name": f"leg {i}", "until": {"time": 0.01}} for i in range(1_000)]
    data["max_time"] = 200.0
    assert len(mission_from_dict(data, source="many", base_dir=None).mission.legs) == 1_000


# --- the gains file -----------------------------------------------------------------------------------


def with_vehicle(tmp_path, gains: str | None, vehicle_text: str | None = None) -> Path:
    """The tour flown by a copy of mares.toml beside ``gains`` as its gains file (none if None)."""
    (tmp_path / "auv.toml").write_text(vehicle_text or (DATA / "mares.toml").read_text())
    if gains is not None:
        (tmp_path / "auv.gains.toml").write_text(gains)
    return written(tmp_path, TOUR_TEXT.replace('vehicle = "mares"', 'vehicle = "auv.toml"'), name="tour.toml")


INVALID_GAINS = [
    ("k_e_negative", "k_e = 2.0 ", "k_e = -2 ", "velocity_vertical.k_e = -2: must be > 0"),
    ("not_toml", "[loop]", "[loop", "not valid TOML: Expected ']' at the end of a table declaration (at line 5, column 6)"),
    ("period_not_whole_steps", "control_period = 0.01 ", "control_period = 0.015 ",
     "loop.control_period = 0.015: must be a whole number of plant steps of 0.01 s (or shorter than one step)"),
    ("period_too_long", "control_period = 0.01 ", "control_period = 5.0 ",
     "loop.control_period = 5.0: must be in [0.001, 1] s (the loops must run faster than the vehicle moves, and a "
     "shorter period only multiplies the ticks)"),
    ("unknown_key", "k_e = 1.0\n", "k_e = 1.0\nk_i = 0.1\n",
     "velocity_horizontal.k_i: unknown key (allowed here: k_e, max_error_u, max_error_r)"),
    ("gain_above_the_control_rate", "K_pz = 1.0 ", "K_pz = 500.0 ",
     "depth_pi.K_pz = 500.0: must be at most 1 / loop.control_period = 100 1/s (a larger gain removes more than the "
     "whole error in one control period)"),
    ("saturation_absurd", "max_w_ref = 0.5 ", "max_w_ref = 1e300 ",
     "depth_pi.max_w_ref = 1e+300: must be in (0, 20] m/s (no AUV is faster through the water)"),
    ("no_hysteresis", "approach_distance = 8.0 ", "approach_distance = 5.0 ",
     "line.approach_distance = 5.0: must exceed line.proximity_distance = 5.0 (hysteresis)"),
]


@pytest.mark.parametrize("case, old, new, message", INVALID_GAINS, ids=[case[0] for case in INVALID_GAINS])
def test_a_broken_gains_file_is_refused_when_the_mission_is_loaded(tmp_path, case, old, new, message):
    """Each of these passed `maresim validate` and crashed `maresim run` with a traceback and exit 1."""
    assert old in GAINS
    path = with_vehicle(tmp_path, GAINS.replace(old, new, 1))
    assert problems_of(path) == [f"vehicle = 'auv.toml': the gains file {tmp_path / 'auv.gains.toml'} is invalid: "
                                 f"{message}"]


def test_a_missing_gains_file_is_named_with_where_it_was_looked_for(tmp_path):
    path = with_vehicle(tmp_path, None)
    message = (f"vehicle = 'auv.toml': the controller gains file is missing: looked for {tmp_path / 'auv.gains.toml'} "
               f"(every vehicle file needs its <vehicle>.gains.toml beside it)")
    assert problems_of(path) == [message]
    for arguments in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "out")]):
        result = runner.invoke(app, arguments)
        assert (result.exit_code, result.stderr) == (2, f"maresim: {path}: {message}\n")
    assert not (tmp_path / "out").exists()


def test_the_run_flies_the_gains_loaded_with_the_mission(tmp_path):
    """fly reads the gains of the LoadedMission; it used to read the file again (and crash on a bad one)."""
    path = with_vehicle(tmp_path, GAINS)
    loaded = load_mission(path, overrides={"max_time": 20.0})
    (tmp_path / "auv.gains.toml").write_text("not TOML at all [")
    assert fly(loaded).log.t[-1] == pytest.approx(20.0)
