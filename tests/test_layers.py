"""No module of maresim imports a layer above its own, against the layer list of the README.

Planted bug it catches: ``maresim.sim.legs`` importing the mission schema for the mode names (sim
would then stand on mission), or the report importing ``bench``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "maresim"


def layer_order() -> dict[str, int]:
    """{top-level part of maresim: its line in the README's list, 0 at the top}."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"checks every import of `src/maresim`\):\n\n```text\n(.*?)```", text, re.S)
    assert block, "the README's layer list is missing"
    return {name: line for line, names in enumerate(block.group(1).splitlines()) for name in names.split()}


def part_of(module: str) -> str:
    """The top-level part (subpackage or module) of a dotted maresim module name."""
    return module.split(".")[1]


def imported_modules(path: Path) -> set[str]:
    """The maresim modules ``path`` imports, anywhere in it (functions included), as dotted names."""
    module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    package = package.removesuffix(".__init__")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            names = [f"{name}.{alias.name}" for alias in node.names] if node.module is None or name == "maresim" else [name]
            found.update(n for n in names if n.startswith("maresim."))
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("maresim."))
    return found


def test_the_readme_lists_every_part_of_the_package():
    parts = {path.stem if path.is_file() else path.name for path in PACKAGE.iterdir()
             if (path.suffix == ".py" and path.stem != "__init__") or (path / "__init__.py").exists()}
    assert parts == set(layer_order())


def test_no_module_imports_a_higher_layer():
    order = layer_order()
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.parent == PACKAGE and path.stem == "__init__":
            continue  # the package's front door re-exports the API
        own = part_of(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
        for target in imported_modules(path):
            if target == "maresim.__version__":
                continue
            if order[part_of(target)] < order[own]:
                upward.append(f"{path.relative_to(PACKAGE)} ({own}) imports {target}")
    assert not upward, "\n".join(upward)
