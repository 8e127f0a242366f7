"""Offsets the kernels read by name (layout.Fields, an IntEnum in the source), never names injected into a module.

A module that reads a name it neither imports, defines nor gets from the builtins would fail at import or in
the compiler, unless something wrote the name into its globals at import (as ``publish(globals(), ...)`` did):
editors and linters then see it undefined. And an IntEnum member must compile to the machine code of the
integer it stands for.
"""

from __future__ import annotations

import ast
import builtins
import re
from enum import IntEnum
from pathlib import Path

import numba
import numpy as np
import pytest

import maresim
from maresim.layout import Fields, Layout

PACKAGE = Path(maresim.__file__).parent
#: Module attributes every module has without binding them.
MODULE_NAMES = {"__file__", "__name__", "__doc__", "__spec__", "__package__", "__loader__", "__path__",
                "__builtins__", "__annotations__", "__dict__", "__qualname__", "__module__", "__class__"}


def _bound(tree: ast.AST) -> set[str]:
    """Every name the module binds anywhere: imports, definitions, parameters, assignment and loop targets, ...
    (coarse: a name bound in one function counts everywhere; enough to see a name nothing binds)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                if alias.name == "*":
                    raise AssertionError(f"line {node.lineno}: a star import hides where names come from")
                names.add((alias.asname or alias.name).split(".")[0])
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
            names.add(node.id)
        elif isinstance(node, ast.ExceptHandler) and node.name:
            names.add(node.name)
        elif isinstance(node, (ast.Global, ast.Nonlocal)):
            names.update(node.names)
        elif isinstance(node, (ast.MatchAs, ast.MatchStar)) and node.name:
            names.add(node.name)
        elif isinstance(node, ast.MatchMapping) and node.rest:
            names.add(node.rest)
    return names


def unbound_names(source: str) -> list[tuple[int, str]]:
    """(line, name) of every name ``source`` reads that it neither binds nor gets from the builtins."""
    tree = ast.parse(source)
    known = _bound(tree) | set(dir(builtins)) | MODULE_NAMES
    return sorted({(node.lineno, node.id) for node in ast.walk(tree)
                   if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) and node.id not in known})


def test_the_check_names_a_name_nothing_binds():
    """The checker itself: a module reading C_X that only an injection could have set is named, with its line;
    imports, definitions, parameters, comprehension variables and builtins are not."""
    source = ("from .tables import Column\nimport numpy as np\n\ndef f(row, n):\n    total = sum(k for k in range(n))\n"
              "    return row[Column.X] + row[C_X] + np.pi + total\n")
    assert unbound_names(source) == [(6, "C_X")]


def test_no_module_reads_a_name_it_does_not_bind():
    """Every name a module of maresim reads resolves to an import, a definition or a builtin: no offset is
    injected into a module's globals (the old ``publish(globals(), LAYOUT.offsets)``). Planted bug it catches:
    ``globals().update(State.__members__)`` put back in model/plant.py and one ``state[PSI]`` read there: the
    test names ``model/plant.py: line ..., PSI``."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        unbound = unbound_names(path.read_text())
        if unbound:
            found[str(path.relative_to(PACKAGE))] = unbound
    assert not found, f"names nothing binds (injected?): {found}"


def test_layout_publish_is_gone():
    """Nothing left to inject names with."""
    from maresim import layout

    assert not hasattr(layout, "publish")


class _Demo(Fields):
    SCALAR = 1
    MATRIX = 9
    LAST = 1


class _Placed(Fields):
    @classmethod
    def block_start(cls) -> int:
        return 20

    @classmethod
    def block_width(cls) -> int | None:
        return 3


def test_fields_offsets_are_the_widths_before_them():
    """A member's value is the sum of the widths declared before it (from its block's start); Layout.of gives
    the same fields, widths and size. Planted bug it catches: an offset counting the member's own width."""
    assert [int(field) for field in _Demo] == [0, 1, 10] and [field.width for field in _Demo] == [1, 9, 1]
    layout = Layout.of("demo", _Demo)
    assert layout.offsets == {"SCALAR": 0, "MATRIX": 1, "LAST": 10} and layout.size == 11
    assert layout.fields is _Demo

    class Block(_Placed):
        A = 1
        B = 2

    assert [int(field) for field in Block] == [20, 21]
    assert Layout.of("block", Block).offsets == {"A": 0, "B": 1}  # relative to the block, as its pack writes it


def test_fields_refuse_a_bad_width_or_a_block_they_overflow():
    """A width below 1 (or not an int), and fields wider than their block, fail at class creation, named."""
    with pytest.raises(ValueError, match="Bad: every field needs a width >= 1, got 0"):
        class Bad(Fields):
            A = 0
    with pytest.raises(ValueError, match="Wide: its fields need more than the 3 slots of its block"):
        class Wide(_Placed):
            A = 2
            B = 2


# The machine code of an IntEnum member against that of the integer it stands for.
class _Offsets(IntEnum):
    Z = 2
    BLOCK = 6


def _by_name(row, state):
    total = 0.0
    for i in range(4):
        total += row[_Offsets.BLOCK + i]
    return total * state[_Offsets.Z]


def _by_number(row, state):
    total = 0.0
    for i in range(4):
        total += row[6 + i]
    return total * state[2]


def _normalised_asm(function) -> list[str]:
    """The function's assembly with numba's mangled symbols, labels and constants' names made anonymous."""
    asm = "\n".join(function.inspect_asm().values())
    names: dict[str, str] = {}
    asm = re.sub(r"_ZN[0-9A-Za-z_$.]+|\.const\.[^\s\",]+|\.LCPI\S+|\.LBB\S+|\.Ltmp\S+|\.Lfunc\S+",
                 lambda m: names.setdefault(m.group(0), f"SYM{len(names)}"), asm)
    asm = asm.replace(function.__name__, "FUNCTION")
    return [line for line in asm.splitlines()
            if line.strip() and not line.lstrip().startswith((".file", ".loc", "#", ".ident", ".size"))]


def test_an_enum_offset_compiles_to_the_machine_code_of_its_number():
    """numba folds an IntEnum member (and its sum with a loop index) as the constant it stands for: the same
    instructions as a literal offset, symbol names apart. Planted bug it catches: _Offsets.Z = 3 (another
    offset, another displacement in the load)."""
    args = (np.arange(16.0), np.arange(16.0))
    by_name = numba.njit(_by_name)
    by_number = numba.njit(_by_number)
    assert by_name(*args) == by_number(*args) == (6 + 7 + 8 + 9) * 2
    assert _normalised_asm(by_name) == _normalised_asm(by_number)


# --- The Python adapters read the plant state by name: no literal index of a state, log or leg vector. ---------

#: The modules checked, and the names each may still index with a number (none is the plant state, the log or a
#: leg row), with why.
NAMED_ONLY = {
    "linear.py": {},
    "envs/mares_env.py": {
        "listed": "the action's four components (ACTION_NAMES), compared with their bounds",
        "low": "the action's lower bounds, in the order of ACTION_NAMES",
        "high": "the action's upper bounds, in the order of ACTION_NAMES",
        "points": "the line's two points",
        "iloc": "the log's last row (a row, not a column)",
        "north": "the rendered track's last sample (a row of the picture's track, not a column)",
        "east": "the rendered track's last sample (a row of the picture's track, not a column)",
    },
}


def _is_integer(node: ast.AST) -> bool:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        node = node.operand
    return isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool)


def _literal_index(index: ast.AST) -> bool:
    """Whether a subscript's index is, or has among its parts or slice bounds, an integer literal."""
    for part in index.elts if isinstance(index, ast.Tuple) else [index]:
        bounds = (part.lower, part.upper) if isinstance(part, ast.Slice) else (part,)
        if any(bound is not None and _is_integer(bound) for bound in bounds):
            return True
    return False


def literal_subscripts(source: str, allowed=()) -> list[tuple[int, str]]:
    """(line, code) of every subscript of a name or attribute by an integer literal (``nav[5]``, ``state[6:12]``,
    ``self.out[:12]``, ``track[:, 2]``) in ``source``, but of the names ``allowed``. A subscript of a call's
    result (``np.linalg.lstsq(...)[0]``: an element of what it returns) is not a vector read."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Subscript) and _literal_index(node.slice):
            value = node.value
            name = value.id if isinstance(value, ast.Name) else value.attr if isinstance(value, ast.Attribute) else None
            if name is not None and name not in allowed:
                found.append((node.lineno, ast.unparse(node)))
    return sorted(found)


def test_the_scan_names_a_literal_index():
    """The scanner itself: a number, a negative number, a slice bound and a tuple's part are found, on names and
    attributes; named fields, variables and the allowed names are not."""
    source = ("def f(nav, state, self, low, i):\n"
              "    a = nav[5] + state[State.PSI] + state[i] + low[0]\n"
              "    b = state[6:12] + self.out[:12] + state[POSE_AND_VELOCITY_SLOTS] + nav[-1]\n"
              "    return track[:, 2], np.linalg.lstsq(a, b)[0]\n")
    assert literal_subscripts(source, allowed={"low"}) == [
        (2, "nav[5]"), (3, "nav[-1]"), (3, "self.out[:12]"), (3, "state[6:12]"), (4, "track[:, 2]")]


def test_the_adapters_read_the_state_by_name():
    """linear.py and envs/mares_env.py index no vector with a literal number, but those NAMED_ONLY allows (the
    action, the line's points): the plant state by State (``state[State.W]``, POSE_AND_VELOCITY_SLOTS), a
    SimulationState by TRUE_STATE. Planted bug it catches: ``navigation[5]`` put back for the heading in
    MaresEnv._observation (found: ``envs/mares_env.py: [(..., 'navigation[5]')]``), and ``self.state[:12] = x``
    in linear._Plant."""
    found = {}
    for module, allowed in NAMED_ONLY.items():
        literal = literal_subscripts((PACKAGE / module).read_text(), allowed)
        if literal:
            found[module] = literal
    assert not found, f"literal indices (name the field: maresim.model.state.State, TRUE_STATE, ...): {found}"


def test_the_named_slots_are_the_plant_state_blocks():
    """The slices the adapters read are the blocks of State: the pose and velocity x ... r, then the four thrusts,
    and a SimulationState's true state is its fields x ... r. Planted bug it catches: TRUE_STATE = slice(0, 12)
    (t read as x)."""
    from maresim.flight.simulation import STATE_FIELDS, TRUE_STATE, SimulationState
    from maresim.model.state import POSE_AND_VELOCITY, POSE_AND_VELOCITY_SLOTS, STATE_NAMES, THRUST_SLOTS

    assert STATE_NAMES[POSE_AND_VELOCITY_SLOTS] == POSE_AND_VELOCITY == (
        "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    assert STATE_NAMES[THRUST_SLOTS] == ("thrust_port", "thrust_starboard", "thrust_fore", "thrust_aft")
    snapshot = SimulationState(float(k) for k in range(1 + len(STATE_FIELDS)))
    assert snapshot[TRUE_STATE] == tuple(getattr(snapshot, name) for name in POSE_AND_VELOCITY)
