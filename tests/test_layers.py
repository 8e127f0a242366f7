"""No module of maresim imports a layer above its own, against the layer list of the README.

Planted bugs it catches: ``maresim.sim.legs`` importing the mission schema for the mode names (sim
would then stand on mission), even inside a function; the report importing ``bench``; a module below the
API importing the front door (``from .. import __version__`` in ``sim/legs.py``: the front door stands on
the line of ``api``).
"""

from __future__ import annotations

import re

from import_graph import PACKAGE, ROOT, import_graph


def layer_order() -> dict[str, int]:
    """{top-level part of maresim: its line in the README's list, 0 at the top}."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"checks every import of `src/maresim`\):\n\n```text\n(.*?)```", text, re.S)
    assert block, "the README's layer list is missing"
    return {name: line for line, names in enumerate(block.group(1).splitlines()) for name in names.split()}


def part_of(module: str) -> str:
    """The top-level part (subpackage or module) of a dotted maresim module name; the package's front door
    (``maresim/__init__.py``, which re-exports the API) stands on the line of ``api``."""
    return module.split(".")[1] if "." in module else "api"


def test_the_readme_lists_every_part_of_the_package():
    parts = {path.stem if path.is_file() else path.name for path in PACKAGE.iterdir()
             if (path.suffix == ".py" and path.stem != "__init__") or (path / "__init__.py").exists()}
    assert parts == set(layer_order())


def test_no_module_imports_a_higher_layer():
    """Every import counts: at module level, inside a function, under TYPE_CHECKING (tests/import_graph.py)."""
    order = layer_order()
    upward = []
    for module, imports in import_graph().items():
        if module == "maresim":
            continue  # the package's front door re-exports the API
        own = part_of(module)
        upward += [f"{edge}: {part_of(edge.target)} is a layer above {own}" for edge in imports
                   if order[part_of(edge.target)] < order[own]]
    assert not upward, "\n".join(upward)
