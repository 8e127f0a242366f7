"""The compiled kernels' on-disk cache is never stale: it is keyed by the source of every module
compiled code can read, not only by the kernel's own file."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from maresim.compiled import COMPILED_SOURCES, PACKAGE, is_cached, kernel
from import_graph import import_graph, module_name

def _covered(path: Path) -> bool:
    relative = path.relative_to(PACKAGE)
    return relative.parts[0] in COMPILED_SOURCES


PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
from maresim.sim.probe_kernel import probe
value = probe()
print(value, sum(probe.stats.cache_hits.values()))
"""


def _probe_package(tmp_path: Path) -> Path:
    """A copy of maresim with a kernel that reads a constant from another module."""
    copy = tmp_path / "src" / "maresim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 1.0\n")
    (copy / "sim" / "probe_kernel.py").write_text(
        "from ..compiled import kernel\nfrom .probe_constant import GAIN\n\n\n@kernel\ndef probe():\n    return GAIN\n")
    return copy


def _run_probe(tmp_path: Path, **environment: str) -> str:
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    done = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "src")], capture_output=True, text=True,
                          check=True, env={**env, **environment})
    return done.stdout.strip()


def test_a_kernel_sees_a_constant_changed_in_another_module(tmp_path):
    """Planted bug it catches: numba's own freshness stamp (the kernel's file alone), with which the third
    process below loads the cached kernel compiled with the old constant and prints 1.0."""
    copy = _probe_package(tmp_path)
    cache = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    assert _run_probe(tmp_path, **cache) == "1.0 0"  # compiled
    assert _run_probe(tmp_path, **cache) == "1.0 1"  # loaded from the cache
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 2.0\n")
    assert _run_probe(tmp_path, **cache) == "2.0 0"  # stale: compiled again


def test_the_cache_goes_to_the_users_cache_folder_not_the_package(tmp_path):
    """Without NUMBA_CACHE_DIR the kernels are cached in the user's cache folder (XDG_CACHE_HOME), and nothing
    is written into the installed package (which may be read-only). Planted bug it catches: numba's in-tree
    locator first (the cache in src/maresim/**/__pycache__)."""
    copy = _probe_package(tmp_path)
    user = {"HOME": str(tmp_path / "home"), "XDG_CACHE_HOME": str(tmp_path / "user-cache")}
    assert _run_probe(tmp_path, **user) == "1.0 0"
    assert _run_probe(tmp_path, **user) == "1.0 1"
    assert not list(copy.rglob("*.nbi"))
    assert list((tmp_path / "user-cache").rglob("probe_kernel.probe-*.nbi"))


def test_a_kernel_without_a_cache_folder_still_compiles_and_runs():
    """Where numba finds no folder to cache in (here: a kernel whose source has no file), the kernel is
    compiled without a cache instead of failing at import."""
    namespace: dict = {}
    exec(compile("def twice(x):\n    return 2.0 * x\n", "<no file>", "exec"), namespace)
    assert kernel(namespace["twice"])(1.5) == 3.0


def test_is_cached_tells_a_compiled_kernel_from_a_stale_one(tmp_path):
    """is_cached (the first run's message, the benchmark's warm flag) is true for a kernel once it has been
    compiled and cached, and false before, and for a kernel that cannot be cached. Planted bug it catches:
    is_cached answering True (or False) whatever the cache holds."""
    package = _probe_package(tmp_path)
    del package
    check = ("import sys; sys.path.insert(0, sys.argv[1]); from maresim.compiled import is_cached;"
             "from maresim.sim.probe_kernel import probe; before = is_cached(probe); probe();"
             "print(before, is_cached(probe))")
    env = {**{k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}, "NUMBA_CACHE_DIR": str(tmp_path / "c")}
    first = subprocess.run([sys.executable, "-c", check, str(tmp_path / "src")], capture_output=True, text=True,
                           check=True, env=env).stdout.split()
    second = subprocess.run([sys.executable, "-c", check, str(tmp_path / "src")], capture_output=True, text=True,
                            check=True, env=env).stdout.split()
    assert first == ["False", "True"] and second == ["True", "True"]
    namespace: dict = {}
    exec(compile("def never(x):\n    return x\n", "<no file>", "exec"), namespace)
    assert not is_cached(kernel(namespace["never"]))


def test_every_module_compiled_code_reads_is_in_the_stamp():
    """Every module that defines a kernel, and every maresim module it imports, is hashed into the cache's
    stamp. Planted bug it catches: a kernel added to a part missing from COMPILED_SOURCES."""
    missing, graph = [], import_graph()
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if "@kernel" not in text and "@inline_kernel" not in text:
            continue
        if not _covered(path):
            missing.append(str(path.relative_to(PACKAGE)))
        for module in {found.target for found in graph[module_name(path)]}:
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


#: A short mission that goes through most of the loop's paths: positioning with latency and dropouts,
#: a thruster fault, legs ended by time and one cut short by max_time, a circle (laps), a waypoints leg (its
#: points read from the leg data table), a goto.
LOOP_PATHS = {
    "name": "loop-paths", "seed": 5, "max_time": 40.0,
    "start": {"position": [0.0, 0.0, 3.0], "attitude_deg": [0.0, 0.0, 20.0]},
    "current": {"velocity": [0.1, -0.2, 0.0]},
    "positioning": {"rate_hz": 0.5, "sigma": 1.0, "latency": 0.5, "dropout": 0.2},
    "faults": [{"kind": "thruster", "time": 25.0, "thruster": "port", "efficiency": 0.5}],
    "legs": [{"name": "circle", "vertical": {"mode": "depth", "depth": 4.0},
              "horizontal": {"mode": "circle", "center": [10.0, 0.0], "radius": 8.0, "u": 0.8},
              "until": {"time": 15.0}},
             {"name": "waypoints", "vertical": {"mode": "depth", "depth": 4.0},
              "horizontal": {"mode": "waypoints", "points": [[10.0, -10.0], [20.0, -10.0], [20.0, 0.0]], "u": 0.8},
              "until": {"time": 10.0}},
             {"name": "goto", "vertical": {"mode": "pitch", "pitch_deg": 5.0},
              "horizontal": {"mode": "goto", "target": [0.0, 20.0], "u": 0.8}}],
}
DUMP_RUN = """
import json, sys
import numpy as np
import maresim
sim = maresim.Simulation(json.loads(sys.argv[1]))
sim.run()
np.save(sys.argv[2], sim._run)
"""


def test_the_compiled_loop_does_what_its_python_source_says(tmp_path):
    """The whole run vector (state, filter, latency history, the legs' times, the log) of a short mission
    flown compiled equals the same flown as plain Python (NUMBA_DISABLE_JIT), NaN where NaN and the numbers
    to 1e-9. Planted bug it catches (it happened): a store the compiler dropped (the end of the leg cut short
    by max_time, written through a borrowed view and never read again, stayed NaN)."""
    import json

    import numpy as np

    vectors = {}
    for mode in ("compiled", "python"):
        env = {key: value for key, value in os.environ.items() if key != "NUMBA_DISABLE_JIT"}
        if mode == "python":
            env["NUMBA_DISABLE_JIT"] = "1"
        subprocess.run([sys.executable, "-c", DUMP_RUN, json.dumps(LOOP_PATHS), str(tmp_path / f"{mode}.npy")],
                       check=True, env=env, capture_output=True, text=True, timeout=600)
        vectors[mode] = np.load(tmp_path / f"{mode}.npy")
    compiled, python = vectors["compiled"], vectors["python"]
    assert compiled.shape == python.shape
    assert np.array_equal(np.isnan(compiled), np.isnan(python)), np.flatnonzero(np.isnan(compiled) != np.isnan(python))
    both = ~np.isnan(compiled)
    assert np.allclose(compiled[both], python[both], rtol=1e-9, atol=1e-9)
