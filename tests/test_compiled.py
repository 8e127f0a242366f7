"""The compiled kernels' on-disk cache is never stale and not thrown away for nothing: its stamp follows the
code of every module compiled code can read (not only the kernel's own file), and not their docstrings,
comments, line numbers or the modules compiled code never reads. And the numba internals it stands on are
checked by name, so that a numba upgrade that moves them fails here rather than silently running uncached."""

from __future__ import annotations

import inspect
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from maresim.compiled import PACKAGE, code_object_key, compiled_sources, is_cached, kernel, package_stamp

PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
from maresim.sim.probe_kernel import probe
value = probe()
print(value, sum(probe.stats.cache_hits.values()))
"""
PROBE_KERNEL = "from ..compiled import kernel\nfrom .probe_constant import GAIN\n\n\n@kernel\ndef probe():\n    return GAIN\n"


def _probe_package(tmp_path: Path) -> Path:
    """A copy of maresim with a kernel that reads a constant from another module."""
    copy = tmp_path / "src" / "maresim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.json"))
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 1.0\n")
    (copy / "sim" / "probe_kernel.py").write_text(PROBE_KERNEL)
    return copy


def _run_probe(tmp_path: Path, **environment: str) -> str:
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    done = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "src")], capture_output=True, text=True,
                          check=True, env={**env, **environment})
    return done.stdout.strip()


def test_a_kernel_sees_a_constant_changed_in_another_module_and_keeps_its_cache_through_comments(tmp_path):
    """Through numba's own caching: a comment and a docstring added above the kernel, and to the module of
    its constant, leave the kernel cached; the constant changed compiles it again. Planted bugs it catches:
    numba's own freshness stamp (the kernel's file alone: the last process loads the kernel compiled with
    the old constant and prints 1.0); numba's line-number file name (the comment moves the kernel to a new,
    empty cache file: "1.0 0"); the stamp of the raw files ("1.0 0" after the comment)."""
    copy = _probe_package(tmp_path)
    cache = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    assert _run_probe(tmp_path, **cache) == "1.0 0"  # compiled
    assert _run_probe(tmp_path, **cache) == "1.0 1"  # loaded from the cache
    (copy / "sim" / "probe_kernel.py").write_text(
        '"""A probe."""\n# a comment\n\n\n' + PROBE_KERNEL.replace("    return", '    """The gain."""\n    return'))
    (copy / "sim" / "probe_constant.py").write_text('"""The gain."""\n\n# a comment\nGAIN = 1.0  # one\n')
    assert _run_probe(tmp_path, **cache) == "1.0 1"  # the same code: still loaded
    (copy / "sim" / "probe_constant.py").write_text("GAIN = 2.0\n")
    assert _run_probe(tmp_path, **cache) == "2.0 0"  # stale: compiled again


def test_the_cache_goes_to_the_users_cache_folder_not_the_package(tmp_path):
    """Without NUMBA_CACHE_DIR the kernels are cached in the user's cache folder (XDG_CACHE_HOME), and nothing
    is written into the installed package (which may be read-only); the cache file is named by the kernel's
    code key, not its line. Planted bug it catches: numba's in-tree locator first (the cache in
    src/maresim/**/__pycache__)."""
    copy = _probe_package(tmp_path)
    user = {"HOME": str(tmp_path / "home"), "XDG_CACHE_HOME": str(tmp_path / "user-cache")}
    assert _run_probe(tmp_path, **user) == "1.0 0"
    assert _run_probe(tmp_path, **user) == "1.0 1"
    assert not list(copy.rglob("*.nbi")) and not list(copy.rglob("*.json"))
    assert [re.fullmatch(r"probe_kernel\.probe-[0-9a-f]{16}\.py\d+\.nbi", index.name) is not None
            for index in (tmp_path / "user-cache").rglob("probe_kernel.probe-*.nbi")] == [True]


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


def _package_copy(tmp_path: Path) -> Path:
    copy = tmp_path / "src" / "maresim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.json"))
    return copy


#: Edits of maresim's source that compiled code cannot see: (file, text found, its replacement).
UNSEEN_EDITS = [
    ("sim/closed_loop.py", "\nfrom __future__ import annotations\n",
     "\n# a comment\n\n\nfrom __future__ import annotations  # and another\n"),
    ("model/dynamics.py", "The force terms of eq. (4)", "The terms of eq. (4)"),  # the module's docstring
    ("model/dynamics.py", '    """out = D_V(nu) nu;', '    """Damping: out = D_V(nu) nu;'),  # a kernel's
    ("model/packed.py", "    MASS = 1  # m (kg)", "    MASS = 1  # the mass m (kg)"),
    ("report/metrics.py", "\nfrom __future__ import annotations\n", "\nfrom __future__ import annotations\nX = 1\n"),
    ("mission/loading.py", "\nfrom __future__ import annotations\n", "\nfrom __future__ import annotations\nX = 1\n"),
]
#: Edits of what compiled code reads, each in another way: a layout field's width (every offset after it),
#: a constant a kernel compiles in, the order of a registry (its mode codes), the Python function that
#: works out the offsets (in a module with no kernel), a kernel's operator.
SEEN_EDITS = [
    ("model/packed.py", "    LIFT = 2  #", "    LIFT = 3  #"),
    ("sim/supervisor.py", "SURFACED_DEPTH = 0.3", "SURFACED_DEPTH = 0.4"),
    ("guidance/registry.py", "    velocity.MODE,\n    heading.MODE,", "    heading.MODE,\n    velocity.MODE,"),
    ("layout.py", "        offset = start + sum(", "        offset = start + 0 + sum("),
    ("model/dynamics.py", "def submerged_fraction(depth, diameter):", "def submerged_fraction(depth, diameter, /):"),
]


def test_the_stamp_follows_what_compiled_code_reads_and_nothing_else(tmp_path):
    """A docstring, a comment, blank lines in a compiled module, or a change in a module compiled code never
    reads (a report module, the mission loader) leave the stamp as it was; a changed layout width, constant,
    registry order or the function that computes the offsets changes it. Each edit is made alone, on a copy,
    with the digests kept in a folder (so that the kept digests are shown to follow an edited file).
    Planted bugs it catches: the digest of a syntax tree with its constants blanked (the width and the
    constants pass unseen); digests kept by file name, not content (no edit is seen); the whole files hashed
    (the comment changes it); every module hashed (the report's edit changes it)."""
    copy = _package_copy(tmp_path)
    digests = tmp_path / "digests"
    digests.mkdir()
    before = package_stamp(copy, str(digests))
    assert package_stamp(copy) == before and (digests / "maresim-code-digests.json").exists()
    for file, found, replacement in UNSEEN_EDITS + SEEN_EDITS:
        path = copy / file
        original = path.read_text()
        assert original.count(found) == 1, (file, found)
        path.write_text(original.replace(found, replacement))
        try:
            changed = package_stamp(copy, str(digests)) != before
        finally:
            path.write_text(original)
        assert changed == ((file, found, replacement) in SEEN_EDITS), (file, found)
    assert package_stamp(copy, str(digests)) == before


def test_kept_digests_that_do_not_fit_are_not_used(tmp_path):
    """The digests kept in the cache folder are used only when the same analyser (compiled.py, the Python
    version) wrote them and the file is whole: digests of another analyser, naming every file of the package
    with one digest and no imports, and a truncated file, give the stamp worked out from the source. Planted
    bug it catches: the kept digests used whoever wrote them (the stamp of the planted digests)."""
    import hashlib
    import json

    copy = _package_copy(tmp_path)
    before = package_stamp(copy)
    digests = tmp_path / "digests"
    digests.mkdir()
    memo = digests / "maresim-code-digests.json"
    keys = [hashlib.sha256(str(file.relative_to(copy.parent)).encode() + b"\0" + file.read_bytes()).hexdigest()
            for file in copy.rglob("*.py")]
    planted = {key: ["0" * 64, True, []] for key in keys}
    memo.write_text(json.dumps({"analyser": "another", "files": planted}))
    assert package_stamp(copy, str(digests)) == before
    memo.write_text(json.dumps({"analyser": json.loads(memo.read_text())["analyser"], "files": planted})[:-40])
    assert package_stamp(copy, str(digests)) == before


def test_a_kernels_code_key_follows_its_code_not_its_place():
    """code_object_key (the kernel's cache file name) is the same for the same function with comments,
    blank lines and a docstring, and different for another constant or operator. Planted bugs it catches:
    the key of the line number; the key of co_code alone (2.0 and 3.0 give the same bytecode)."""
    def function(source: str):
        namespace: dict = {}
        exec(compile(source, "<probe>", "exec"), namespace)
        return namespace["gain"]

    plain = "def gain(x):\n    return 2.0 * x\n"
    keys = {code_object_key(function(source)) for source in (
        plain, "# a comment\n\n\n" + plain, plain.replace(":\n", ':\n    """The gain."""  # doubled\n', 1))}
    assert len(keys) == 1
    assert code_object_key(function(plain.replace("2.0", "3.0"))) not in keys
    assert code_object_key(function(plain.replace("*", "+"))) not in keys


def test_a_kernels_code_key_is_the_same_in_every_process():
    """A set of strings among a kernel's constants is iterated in an order that changes with the process's
    string hashing: the key sorts it. Planted bug it catches: repr of the set (another key, so another
    cache file, in each process)."""
    script = ("from maresim.compiled import code_object_key\n"
              "def mode(name):\n    return name in {'alpha', 'beta', 'gamma', 'delta', 'epsilon'}\n"
              "print(code_object_key(mode))\n")
    keys = {subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": str(seed)}).stdout.strip() for seed in range(3)}
    assert len(keys) == 1


def test_every_module_compiled_code_reads_is_in_the_stamp():
    """Every module that holds a compiled kernel once maresim is imported, and every maresim module, function
    or class such a module holds, is among compiled_sources (which are found from the source, not from the
    imported modules). Planted bugs it catches: a from-import's names not followed (``from . import
    leg_table as L``); ``kernel`` and ``inline_kernel`` missing from COMPILING_NAMES (their modules unseen)."""
    import importlib
    import pkgutil
    import types

    from numba.core.dispatcher import Dispatcher

    import maresim

    covered = set(compiled_sources())
    modules = [importlib.import_module(info.name)
               for info in pkgutil.walk_packages(maresim.__path__, "maresim.")]
    missing, kernels = [], 0
    for module in modules:
        held = vars(module)
        defined = [value for value in held.values()
                   if isinstance(value, Dispatcher) and value.py_func.__module__ == module.__name__]
        if not defined:
            continue
        kernels += len(defined)
        sources = {module}
        for value in held.values():
            value = value.py_func if isinstance(value, Dispatcher) else value
            name = value.__name__ if isinstance(value, types.ModuleType) else getattr(value, "__module__", None)
            if isinstance(name, str) and name.startswith("maresim") and name in sys.modules:
                sources.add(sys.modules[name])
        missing += [f"{module.__name__}: {source.__name__}" for source in sources
                    if Path(source.__file__).resolve() not in covered]
    assert kernels > 30 and not missing, missing


#: The numba internals maresim.compiled uses (numba names them private: an upgrade may move them), and why.
NUMBA_INTERNALS = "pyproject.toml pins numba to the versions tested; this one moved or changed"


def test_numbas_cache_internals_are_where_maresim_expects_them():
    """Each private numba API of maresim.compiled's cache, checked by name: the locator list of CacheImpl
    (maresim's locators put first), the three locator classes and the methods maresim overrides or calls,
    the file name built from get_disambiguator, and the index a dispatcher's cache loads (is_cached, which
    answers False on any surprise, would otherwise say "not cached" for ever). Planted bug it catches:
    maresim's locators put last in the list (numba's own in-tree locator would win)."""
    from numba.core import caching

    from numba.core.dispatcher import Dispatcher

    from maresim import compiled
    from maresim.model import kinematics

    locators = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    assert isinstance(locators, list), f"numba.core.caching.CacheImpl._locator_classes is gone: {NUMBA_INTERNALS}"
    assert locators[:3] == compiled._LOCATORS, "maresim's cache locators are not first in CacheImpl._locator_classes"
    for name in ("UserProvidedCacheLocator", "UserWideCacheLocator", "InTreeCacheLocator"):
        located = getattr(caching, name, None)
        assert isinstance(located, type), f"numba.core.caching.{name} is gone: {NUMBA_INTERNALS}"
        for method in ("from_function", "get_cache_path", "get_source_stamp", "get_disambiguator"):
            assert callable(getattr(located, method, None)), f"numba.core.caching.{name}.{method} is gone: {NUMBA_INTERNALS}"
        assert list(inspect.signature(located.__init__).parameters) == ["self", "py_func", "py_file"], \
            f"numba.core.caching.{name}.__init__ takes other arguments: {NUMBA_INTERNALS}"
    assert "get_disambiguator" in inspect.getsource(caching.CacheImpl.get_filename_base), \
        f"numba.core.caching.CacheImpl.get_filename_base no longer names files by get_disambiguator: {NUMBA_INTERNALS}"
    cached = [value for value in vars(kinematics).values() if isinstance(value, Dispatcher)]
    assert cached, "maresim.model.kinematics has no kernel to check the cache of"
    index = getattr(getattr(getattr(cached[0], "_cache", None), "_cache_file", None), "_load_index", None)
    assert callable(index), f"Dispatcher._cache._cache_file._load_index (is_cached) is gone: {NUMBA_INTERNALS}"
    assert isinstance(cached[0]._cache._impl.locator, tuple(compiled._LOCATORS)), \
        "a maresim kernel's cache is not located by maresim's locators"
    assert isinstance(index(), dict), f"Dispatcher._cache._cache_file._load_index returns no dict: {NUMBA_INTERNALS}"


def test_numbas_code_generation_internals_are_where_view_expects_them():
    """Each private numba API that compiled.view's code generation calls, checked by name and arguments:
    make_array, populate_array (the keywords view passes), impl_ret_untracked, cgutils.pack_array and
    get_null_value. Planted bug it catches: a keyword of populate_array renamed in this list of expected
    names (``strides`` as ``stride``): this test names it, as it would a numba that renamed it."""
    from numba.core import cgutils, imputils
    from numba.np import arrayobj

    expected = {
        (arrayobj, "make_array"): ["array_type"],
        (arrayobj, "populate_array"): ["array", "data", "shape", "strides", "itemsize", "meminfo", "parent"],
        (imputils, "impl_ret_untracked"): ["ctx", "builder", "retty", "ret"],
        (cgutils, "pack_array"): ["builder", "values"],
        (cgutils, "get_null_value"): ["ltype"],
    }
    for (module, name), arguments in expected.items():
        function = getattr(module, name, None)
        assert callable(function), f"{module.__name__}.{name} is gone: {NUMBA_INTERNALS}"
        parameters = list(inspect.signature(function).parameters)
        assert all(argument in parameters for argument in arguments), \
            f"{module.__name__}.{name} takes {parameters}, compiled.view passes {arguments}: {NUMBA_INTERNALS}"


def test_a_generated_switch_runs_the_kernel_of_its_code_inline_or_not():
    """generated_switch(code, ...) returns kernels[code](...) for every code, whether the kernel is an inline
    kernel (called through a plain compiled copy) or a kernel, and the last kernel's result for a code past
    the end. Planted bugs it catches: codes shifted by one; the copy of an inline kernel made of another."""
    from maresim.compiled import generated_switch, inline_kernel

    namespace: dict = {}
    exec(compile("def double(x, y):\n    return 2.0 * x + y\n"
                 "def triple(x, y):\n    return 3.0 * x + y\n"
                 "def negate(x, y):\n    return -x + y\n", "<probe>", "exec"), namespace)
    switch = generated_switch("probe_switch", (inline_kernel(namespace["double"]), kernel(namespace["triple"]),
                                               inline_kernel(namespace["negate"])), ("x", "y"))
    assert [switch(code, 5.0, 0.5) for code in range(4)] == [10.5, 15.5, -4.5, -4.5]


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


SAVER = """
import sys
from numba.core import caching
import maresim.compiled  # noqa: F401  (numba's cache saves under maresim's lock from here on)
folder, who, keys, start_file = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
cache = caching.IndexDataCacheFile(cache_path=folder, filename_base="probe", source_stamp="stamp")
open(start_file + str(who), "w").close()
import os, time
while not all(os.path.exists(start_file + str(other)) for other in range(2)):
    time.sleep(0.001)
for key in range(keys):
    cache.save((who, key), (who, key, "machine code" * 10))
"""


def test_two_processes_saving_one_kernels_signatures_each_keep_their_own(tmp_path):
    """Two processes save 200 signatures each of one kernel into one cache at once (a sweep's workers compiling
    on a cold cache): afterwards every signature loads its own data. numba alone picks data file names from an
    unlocked read of the index: measured 2-5 signatures loading another's machine code and 7-18 lost, in each
    of three tries. Planted: compiled.py's lock not installed (the save left as numba's) fails. The lock is one
    file of the folder, not one beside each index (planted: the lock file named after the index, as it was)."""
    from numba.core import caching

    assert getattr(caching.IndexDataCacheFile.save, "maresim_locked", False), \
        "numba.core.caching.IndexDataCacheFile.save is not maresim's locked save"
    keys, start = 200, str(tmp_path / "started-")
    (tmp_path / "cache").mkdir()  # numba's locator makes the folder before a cache file is used
    savers = [subprocess.Popen([sys.executable, "-c", SAVER, str(tmp_path / "cache"), str(who), str(keys), start])
              for who in range(2)]
    assert [saver.wait(timeout=120) for saver in savers] == [0, 0]
    cache = caching.IndexDataCacheFile(cache_path=str(tmp_path / "cache"), filename_base="probe",
                                       source_stamp="stamp")
    loaded = {(who, key): cache.load((who, key)) for who in range(2) for key in range(keys)}
    lost = [key for key, data in loaded.items() if data is None]
    crossed = [key for key, data in loaded.items() if data is not None and data[:2] != key]
    assert not lost and not crossed, f"{len(lost)} signatures lost, {len(crossed)} loading another's data"
    left = sorted(path.name for path in (tmp_path / "cache").iterdir()
                  if not re.fullmatch(r"probe\.(nbi|\d+\.nbc)", path.name))  # all but the index and the data
    assert left == ["maresim-cache-saves.lock"], left
