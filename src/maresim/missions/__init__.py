"""Missions shipped with maresim: ``default.toml`` is the tour that ``maresim run`` flies with no file;
``paper/`` holds the missions of the paper's experiments (section IV).

They travel inside the installed package, so they are reachable without the repository: by name
(``"tour"``, ``"paper/line"``; :func:`shipped_missions`), or copied out for editing
(:func:`copy_missions`). The tour is listed as ``tour``; ``default``, its file's name, is accepted too.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import InputError

FOLDER = Path(__file__).parent
DEFAULT_MISSION = FOLDER / "default.toml"
#: The missions of the paper's experiments (section IV); the repository links them as missions/paper/.
PAPER_MISSIONS = FOLDER / "paper"


#: The name the tour (DEFAULT_MISSION) is listed and flown by; the name of its file, ``default``, is accepted too.
TOUR = "tour"
#: Other names a shipped mission is found by: {alias: listed name}.
ALIASES = {DEFAULT_MISSION.stem: TOUR}

#: What a mission argument that is neither a file nor a shipped mission's name gets.
NOT_FOUND = "file not found (nor is it the name of a shipped mission: `maresim missions` lists them)"


def shipped_missions() -> dict[str, Path]:
    """{name: file} of every shipped mission; the name is its path in the package without ``.toml`` (the tour's
    is TOUR), in the order of the names."""
    named = {TOUR if path == DEFAULT_MISSION else path.relative_to(FOLDER).with_suffix("").as_posix(): path
             for path in FOLDER.rglob("*.toml")}
    return dict(sorted(named.items()))


def resolve_mission(name_or_path: str | Path) -> Path:
    """A mission file: ``name_or_path`` itself when it exists, else the shipped mission of that name (with or
    without ``.toml``; or one of ALIASES); an InputError (NOT_FOUND) when it is neither."""
    path = Path(name_or_path)
    try:
        found = path.exists() or path.is_symlink()
    except OSError as exc:  # a name too long for the file system (ENAMETOOLONG), ...
        text = str(name_or_path)
        raise InputError([f"cannot be looked up: {exc.strerror or exc}"],
                         source=text if len(text) <= 120 else text[:100] + "...") from None
    if found:
        return path
    shipped = shipped_missions()
    name = path.as_posix().removesuffix(".toml")
    name = ALIASES.get(name, name)
    if name in shipped:
        return shipped[name]
    raise InputError([NOT_FOUND], source=str(name_or_path))


def copy_missions(folder: Path) -> list[Path]:
    """Copy every shipped mission into ``folder`` (created), keeping their layout; refuses to overwrite."""
    folder = Path(folder)
    targets = {path: folder / path.relative_to(FOLDER) for path in shipped_missions().values()}
    existing = [str(target) for target in targets.values() if target.exists()]
    if existing:
        raise InputError([f"would overwrite {', '.join(existing[:3])}{' and more' if len(existing) > 3 else ''}: "
                          f"choose an empty folder"], source=str(folder))
    for source, target in targets.items():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
    return list(targets.values())
