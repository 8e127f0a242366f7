"""The compiled kernels' on-disk cache is never stale: it is keyed by the source of every module
compiled code can read, not only by the kernel's own file."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from maresim.compiled import COMPILED_SOURCES, PACKAGE
from test_layers import imported_modules

PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
from maresim.sim.probe_kernel import probe
print(probe())
"""


def _covered(path: Path) -> bool:
    relative = path.relative_to(PACKAGE)
    return relative.parts[0] in COMPILED_SOURCES


def test_a_kernel_sees_a_constant_changed_in_another_module(tmp_path):
    """Planted bug it catches: numba's own freshness stamp (the kernel's file alone), with which the second
    process below loads the cached kernel compiled with the old constant and prints 1.0."""
    copy = tmp_path / "src" / "maresim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 1.0\n")
    (copy / "sim" / "probe_kernel.py").write_text(
        "from ..compiled import kernel\nfrom .probe_constant import GAIN\n\n\n@kernel\ndef probe():\n    return GAIN\n")

    def run() -> str:
        done = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "src")], capture_output=True, text=True,
                              check=True)
        return done.stdout.strip()

    assert run() == "1.0"
    assert list((copy / "sim" / "__pycache__").glob("probe_kernel.probe-*.nbi")), "the kernel was not cached"
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 2.0\n")
    assert run() == "2.0"


def test_every_module_compiled_code_reads_is_in_the_stamp():
    """Every module that defines a kernel, and every maresim module it imports, is hashed into the cache's
    stamp. Planted bug it catches: a kernel added to a part missing from COMPILED_SOURCES."""
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if "@kernel" not in text and "@inline_kernel" not in text:
            continue
        if not _covered(path):
            missing.append(str(path.relative_to(PACKAGE)))
        for module in imported_modules(path):
            parts = module.split(".")[1:]
            target = PACKAGE.joinpath(*parts)
            target = target / "__init__.py" if target.is_dir() else target.with_suffix(".py")
            if target.exists() and not _covered(target):
                missing.append(f"{path.relative_to(PACKAGE)} imports {module}")
    assert not missing, missing


def test_view_is_the_reshaped_slice_and_writes_through():
    """compiled.view, compiled and interpreted, is ``array[start:start + size].reshape(shape)``: the same
    values in the same order, and a write through it lands in the array. Planted bugs it catches: strides
    in the wrong order (a transposed table), an offset counted in bytes instead of items."""
    import numpy as np
    from numba import njit

    from maresim.compiled import view

    def read_and_write(array):
        flat, table, block = view(array, 3, 5), view(array, 10, (4, 3)), view(array, 30, (2, 3, 4))
        table[2, 1] = -1.0
        return flat.sum() + 10.0 * table[3, 2] + 100.0 * block[1, 2, 3] + 1000.0 * table.shape[0] + block.shape[2]

    expected_array = np.arange(60.0)
    expected = read_and_write(expected_array)  # the plain-Python form: numpy's slice and reshape
    assert expected == sum(range(3, 8)) + 10.0 * 21 + 100.0 * 53 + 4000.0 + 4 and expected_array[17] == -1.0
    array = np.arange(60.0)
    assert njit(read_and_write)(array) == expected
    assert np.array_equal(array, expected_array)
