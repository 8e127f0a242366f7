"""Small things a user trips on (issue 19, item 10): the help texts say what their source says, the tour is
flown by the name it is listed by, and a sweep's table keeps the dispersion file's order."""

from __future__ import annotations

import re

import typer.main
from typer.testing import CliRunner

from maresim.cli import app

runner = CliRunner()


def _commands(command, path: tuple[str, ...] = ()):
    """(the words that call it, the command) of every command of the app, groups included."""
    yield path, command
    if hasattr(command, "commands"):  # a group (typer's own, not necessarily a subclass of click's)
        for name, sub in command.commands.items():
            yield from _commands(sub, (*path, name))


def _flat(text: str) -> str:
    """Text with the help panels' frames and the line breaks gone: words separated by single spaces."""
    return " ".join(re.sub(r"[\u2500-\u257f]", " ", text).split())


def test_every_help_text_with_brackets_shows_them():
    """Rich's markup reads "[gains]" as a style and drops it: "gains overrides ( K_pd = 0.2), over the
    mission's ." Every option's help that holds a bracket is shown with its brackets (the source's escapes,
    a backslash before "[", removed).

    Planted: the --gains help without its escapes (the garbled text of the issue)."""
    checked = []
    for path, command in _commands(typer.main.get_command(app)):
        helps = [param.help for param in command.params if getattr(param, "help", None) and "[" in param.help]
        if not helps:
            continue
        shown = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "300", "TERMINAL_WIDTH": "300"})
        assert shown.exit_code == 0, shown.output
        for text in helps:
            assert _flat(text.replace("\\[", "[")) in _flat(shown.output), (path, text)
            checked.append(text)
    assert any("[gains]" in text for text in checked) and any("[k]" in text for text in checked)


def test_the_tour_is_listed_as_tour_and_flown_by_that_name_or_its_files(tmp_path, monkeypatch):
    """`maresim missions` lists the tour as "tour"; `maresim run tour` flies it, and "default" (its file's name)
    still finds it.

    Planted: shipped_missions listing it as "default" with no alias: `maresim run tour` exits 2."""
    from maresim.missions import DEFAULT_MISSION, resolve_mission

    monkeypatch.chdir(tmp_path)
    listed = runner.invoke(app, ["missions"])
    names = {line.split()[0]: line.split()[1] for line in listed.output.splitlines()}
    assert "tour" in names and "default" not in names and names["tour"] == str(DEFAULT_MISSION)
    assert resolve_mission("tour") == resolve_mission("default") == resolve_mission("tour.toml") == DEFAULT_MISSION
    flown = runner.invoke(app, ["run", "tour", "--out", str(tmp_path / "tour"), "--no-plots"])
    assert flown.exit_code == 0, flown.output
    assert "tour: completed" in flown.output and (tmp_path / "tour" / "summary.json").exists()


def test_the_dispersed_columns_keep_the_dispersion_files_order(tmp_path):
    """docs/campaigns.md: the dispersed.<path> columns of runs.parquet come in the order of the dispersion
    file; this file lists them in no alphabetical order, and its own text (read here) is the reference.

    Planted: the dispersed columns sorted by name (start.x, ..., current.speed first)."""
    import tomllib
    from pathlib import Path

    import pyarrow.parquet as pq

    from maresim.campaign.sweep import SweepPlan, run_sweep

    dispersion = tmp_path / "order.toml"
    dispersion.write_text('[parameters]\n'
                          '"start.x" = { distribution = "uniform", low = -1.0, high = 1.0 }\n'
                          '"plant.thrusters[0].max_force" = { distribution = "uniform", low = 0.9, high = 1.1 }\n'
                          '"gains.goto.K_px" = { distribution = "uniform", low = 0.9, high = 1.1 }\n'
                          '"current.speed" = { distribution = "uniform", low = 0.0, high = 0.2 }\n')
    in_file = list(tomllib.loads(dispersion.read_text())["parameters"])
    assert in_file != sorted(in_file)
    short = Path(__file__).parent / "data" / "sweep_short_station.toml"
    run_sweep(SweepPlan(mission_path=short, runs=2, seed=1, dispersion_path=dispersion), tmp_path / "out", jobs=1,
              plots=False)
    columns = pq.read_table(tmp_path / "out" / "runs.parquet").column_names
    assert [name for name in columns if name.startswith("dispersed.")] == [f"dispersed.{path}" for path in in_file]
