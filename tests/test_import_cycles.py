"""No two modules of maresim import each other, directly or around a longer loop, counting the imports
inside functions: a cycle "broken" by a function-level import still ties the two modules into one (each
needs the other to work, and the order the imports run in decides whether they do).

Planted bugs it catches: ``from .mission_run import result_of`` put back inside ``Simulation.result``
(the test names ``maresim.flight.mission_run -> maresim.flight.simulation -> maresim.flight.mission_run``),
``from .sweep import SUMMARY_FILE`` put back into ``campaign/summary.py``, and, in the graph builder
(tests/import_graph.py), reading only a module's top-level statements or resolving ``from . import x`` to
the package instead of its submodule ``x`` (the synthetic package below then shows no cycle).
"""

from __future__ import annotations

from pathlib import Path

from import_graph import PACKAGE, cycles, describe, import_graph


def test_no_import_cycle_in_maresim():
    found = cycles(import_graph())
    assert not found, "modules importing each other (a function-level import counts):\n" + "\n".join(
        describe(cycle) for cycle in found)


def test_every_import_names_a_module_of_the_package():
    """Every resolved import is a module that exists (a relative import resolved wrongly would point nowhere
    and drop out of the graph unseen)."""
    graph = import_graph()
    unknown = [str(edge) for edges in graph.values() for edge in edges if edge.target not in graph]
    assert not unknown, "\n".join(unknown)


def test_the_graph_holds_the_lazy_imports():
    """The lazy imports of the real package are edges: ``run_sweep`` imports the sweep's summary (which
    imports matplotlib) inside the function; ``summary.py`` imports the dispersion module inside two."""
    graph = import_graph()
    assert PACKAGE.is_dir()
    targets = {name: {edge.target for edge in edges} for name, edges in graph.items()}
    assert "maresim.campaign.summary" in targets["maresim.campaign.sweep"]
    assert "maresim.campaign.dispersion" in targets["maresim.campaign.summary"]


def _write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text, encoding="utf-8")
    return root / "pkg"


def test_a_cycle_through_a_function_level_import_is_named_in_order(tmp_path):
    """A package whose loop runs through a function-level import, ``from . import x`` of a submodule and a
    relative import of a name: the cycle is found and named module by module, each with its line."""
    package = _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "import os\n\n\ndef f():\n    from .sub import b\n    return b, os\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/b.py": "from . import c\n",
        "pkg/sub/c.py": "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from ..a import f\n",
        "pkg/d.py": "import pkg.sub.c\nfrom pkg import a\n",  # into the cycle, not on it
    })
    graph = import_graph(package)
    assert {name: sorted(edge.target for edge in edges) for name, edges in graph.items()} == {
        "pkg": [], "pkg.a": ["pkg.sub.b"], "pkg.sub": [], "pkg.sub.b": ["pkg.sub.c"], "pkg.sub.c": ["pkg.a"],
        "pkg.d": ["pkg.a", "pkg.sub.c"]}
    found = cycles(graph)
    assert len(found) == 1
    text = describe(found[0])
    assert text.splitlines()[0] == "pkg.a -> pkg.sub.b -> pkg.sub.c -> pkg.a"
    assert "pkg.a imports pkg.sub.b (" in text and "a.py:5)" in text
    assert "pkg.sub.c imports pkg.a (" in text and "c.py:4)" in text


def test_two_separate_cycles_are_both_named(tmp_path):
    package = _write(tmp_path, {
        "pkg/__init__.py": "", "pkg/a.py": "from . import b\n", "pkg/b.py": "def g():\n    from .a import x\n",
        "pkg/c.py": "from .d import y\n", "pkg/d.py": "from pkg import c\n", "pkg/e.py": "from . import a, c\n",
    })
    assert [describe(cycle).splitlines()[0] for cycle in cycles(import_graph(package))] == [
        "pkg.a -> pkg.b -> pkg.a", "pkg.c -> pkg.d -> pkg.c"]
