"""The machine code of run_ticks, with numba's symbol names made anonymous: to check that a refactor leaves it
unchanged (tests/test_named_offsets.py checks the same on a small kernel, cheaply).

Compile from scratch (a fresh numba cache: a kernel loaded from the cache has no assembly to show), once per
source tree, and compare::

    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=<tree>/src .venv/bin/python tests/asm_of_run_ticks.py before.txt
    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=src .venv/bin/python tests/asm_of_run_ticks.py after.txt
    diff before.txt after.txt

Each run flies the default mission (it compiles the loop: 1-3 minutes), prints how long that took and the
best of 5 flights after it, and writes the normalised assembly to the given file.
"""

from __future__ import annotations

import hashlib
import re
import sys
import time

#: What differs between two compilations of the same code: numba's mangled names (they carry module paths
#: and unique ids), the names of constants and labels, and the sizes of the strings that hold names.
_SYMBOL = re.compile(r"_ZN[0-9A-Za-z_$.]+|\.const\.[^\s\",]+|cfunc\.\S+|\.LCPI\S+|\.LBB\S+|\.Ltmp\S+|\.Lfunc\S+")
_SKIPPED = (".file", ".loc", "#", ".ident", ".size")


def normalised(asm: str) -> list[str]:
    """The lines of ``asm`` with each symbol renamed by its order of first appearance, directives that only
    name or size things left out."""
    names: dict[str, str] = {}
    text = _SYMBOL.sub(lambda m: names.setdefault(m.group(0), f"SYM{len(names)}"), asm)
    return [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith(_SKIPPED)]


def main(out: str) -> None:
    from maresim import api
    from maresim.missions import DEFAULT_MISSION
    from maresim.sim import closed_loop

    start = time.perf_counter()
    api.fly(DEFAULT_MISSION)
    compiled = time.perf_counter() - start
    flights = []
    for _ in range(5):
        start = time.perf_counter()
        api.fly(DEFAULT_MISSION)
        flights.append(time.perf_counter() - start)
    lines = normalised("\n".join(closed_loop.run_ticks.inspect_asm().values()))
    with open(out, "w") as file:
        file.write("\n".join(lines) + "\n")
    digest = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]
    sys.stdout.write(f"first flight {compiled:.1f} s, best of 5 {min(flights):.3f} s; {len(lines)} lines, "
                     f"sha256 {digest}\n")


if __name__ == "__main__":
    main(sys.argv[1])
