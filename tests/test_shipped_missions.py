"""The missions shipped inside the package are reachable without the repository: listed, flown by name,
copied out for editing; and the first run says that it compiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.missions import FOLDER, resolve_mission, shipped_missions

runner = CliRunner()


def _package_files() -> dict[str, bytes]:
    """Every .toml under the package's missions folder, found here by walking it."""
    found = {}
    for root, _, names in os.walk(FOLDER):
        for name in names:
            if name.endswith(".toml"):
                path = Path(root) / name
                found[path.relative_to(FOLDER).as_posix()[:-len(".toml")]] = path.read_bytes()
    return found


def test_every_shipped_mission_is_listed_by_name():
    """Planted bug it catches: the names taken from the top folder only (the paper's missions missing)."""
    files = _package_files()
    assert {"default", "paper/line", "paper/circle", "paper/station", "paper/vertical"} <= set(files)
    files["tour"] = files.pop("default")  # the tour is listed by its name (its file is default.toml)
    assert {name: path.read_bytes() for name, path in shipped_missions().items()} == files
    listed = runner.invoke(app, ["missions"])
    assert listed.exit_code == 0
    assert [line.split()[0] for line in listed.output.splitlines()] == sorted(files)


def test_a_shipped_mission_is_found_by_name_from_any_folder(tmp_path, monkeypatch):
    """From a folder without the repository, "paper/line" (with or without .toml) is the shipped file, a file
    of that name in the folder wins, and an unknown name is refused with the shipped names."""
    monkeypatch.chdir(tmp_path)
    assert resolve_mission("paper/line").read_bytes() == (FOLDER / "paper" / "line.toml").read_bytes()
    assert resolve_mission("paper/line.toml") == resolve_mission("paper/line")
    checked = runner.invoke(app, ["validate", "paper/line"])
    assert checked.exit_code == 0 and "valid" in checked.output
    assert maresim.load_mission("paper/station").path == FOLDER / "paper" / "station.toml"
    (tmp_path / "default.toml").write_text("not a mission")
    assert resolve_mission("default.toml") == Path("default.toml")
    refused = runner.invoke(app, ["validate", "paper/lines"])
    assert refused.exit_code == 2
    assert "nor is it the name of a shipped mission" in refused.output


def test_the_missions_are_copied_out_once(tmp_path):
    """Copied with their layout and bytes; a second copy into the same folder is refused, nothing overwritten."""
    done = runner.invoke(app, ["missions", "copy", str(tmp_path / "mine")])
    assert done.exit_code == 0, done.output
    copied = {path.relative_to(tmp_path / "mine").as_posix()[:-len(".toml")]: path.read_bytes()
              for path in (tmp_path / "mine").rglob("*.toml")}
    assert copied == _package_files()
    (tmp_path / "mine" / "default.toml").write_text("# edited\n")
    again = runner.invoke(app, ["missions", "copy", str(tmp_path / "mine")])
    assert again.exit_code == 2 and "would overwrite" in again.output
    assert (tmp_path / "mine" / "default.toml").read_text() == "# edited\n"


@pytest.mark.parametrize("cached", [True, False])
def test_the_first_run_says_it_compiles(tmp_path, monkeypatch, cached):
    """maresim run tells, on stderr, that the kernels are being compiled only when they are not cached."""
    import maresim.compiled

    monkeypatch.setattr(maresim.compiled, "is_cached", lambda dispatcher: cached)
    mission = tmp_path / "short.toml"
    mission.write_text((FOLDER / "paper" / "vertical.toml").read_text().replace("max_time = ", "max_time = 5.0 #"))
    result = runner.invoke(app, ["run", str(mission), "--out", str(tmp_path / "run"), "--no-plots"])
    assert ("compiling maresim's kernels" in result.output) is (not cached)
