"""The one place where the compilation options of maresim's kernels are set.

``kernel`` is numba's ``njit`` with an on-disk cache (so a second process starts warm), numpy's
floating-point error model (no Python-style checks on every division, which the kernels guard
themselves where it matters), and no fast-math: arithmetic follows the source exactly, so results are
bit-for-bit the same from one process to the next (a reassociated loop may be vectorised differently
with the alignment of its arrays) and symmetric manoeuvres stay symmetric (a fused multiply-add turns
0.1 * f - 0.1 * f into a round-off residue that the open-loop yaw instability then grows).

``inline_kernel`` is the same, inlined into its callers by LLVM (numba's ``forceinline``: the kernel is
compiled once, on its own, and LLVM copies its machine-independent code into every caller). The small kernels
that receive array views (a row of a workspace, a slice of the state) use it: a view passed into a call
that stays a call costs a reference count on every tick, which was most of the time of a plant step.
Not numba's own ``inline="always"``, which copies the kernel's numba IR into every call site and types,
lowers and optimises each copy again: numba's passes grow faster than the function they work on, and
the cold compile spent most of its time there (the RK4 step, holding four copies of the plant's
derivative, took 37 s of CPU with them, under 3 s with LLVM's inlining; the whole cold compile 62 s, then
about 30 s, on a 2-core EPYC), for code that runs no faster (LLVM inlines the same body).

The cache is kept fresh by the code of every module compiled code can read, not only the kernel's
own file: numba alone would reuse a cached closed loop after a constant it compiled in (a layout
offset, a mode code of the generated dispatch) changed in another module, and fly the old code. Those
modules are found from the source (:func:`compiled_sources`: the modules that define compiled code and
every maresim module they import), and each counts by its syntax tree without docstrings
(:func:`analyse_source`), so that a comment, a docstring, or an edit of a module compiled code does not
import (a report, the mission loader) keeps the cache; a kernel's cache file is named by its code
(:func:`code_object_key`), not by its line, so that lines added above it keep it too.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import math
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from types import CodeType
from typing import NamedTuple

from numba import njit, types
from numba.core import caching, cgutils
from numba.core.compiler import CompilerBase, DefaultPassBuilder, Flags, compile_extra
from numba.core.compiler_lock import global_compiler_lock
from numba.core.compiler_machinery import FunctionPass, PassManager, register_pass
from numba.core.imputils import impl_ret_untracked
from numba.core.registry import cpu_target
from numba.extending import intrinsic, overload
from numba.np.arrayobj import make_array, populate_array

PACKAGE = Path(__file__).resolve().parent
#: The names that make compiled code (maresim's kernel factories, numba's compiling decorators): a module that
#: imports one of them from ``maresim.compiled`` or numba, or spells ``numba.<name>``, defines compiled code.
COMPILING_NAMES = frozenset({
    "kernel", "released_kernel", "inline_kernel", "generated_switch", "view", "njit", "jit", "generated_jit",
    "vectorize", "guvectorize", "cfunc", "stencil", "overload", "overload_method", "overload_attribute",
    "intrinsic", "register_jitable", "lower_builtin", "type_callable"})
_SPELLED_COMPILING = re.compile(rb"\b(?:numba|compiled)\.(?:%s)\b" % "|".join(sorted(COMPILING_NAMES)).encode())
#: The file, in a cache folder, of the code digests of maresim's files by their content (a cache of
#: :func:`analyse_source`, so that a process does not parse the package to learn its stamp).
DIGESTS_FILE = "maresim-code-digests.json"
#: The file, in a cache folder, whose lock numba's saves into that folder take (:func:`_saved_under_lock`).
SAVE_LOCK_FILE = "maresim-cache-saves.lock"


class SourceAnalysis(NamedTuple):
    """What the cache's stamp needs of one source file."""

    digest: str  # SHA-256 of its syntax tree without docstrings (comments and line numbers are not in it)
    compiling: bool  # it defines compiled code (COMPILING_NAMES)
    imports: tuple[str, ...]  # the dotted maresim modules it imports, anywhere in it (functions included)


def _statements(body: list) -> Iterator[ast.AST]:
    for statement in body:
        yield statement
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            inner = getattr(statement, field, None)
            if isinstance(inner, list):
                yield from _statements(inner)


def _is_string_statement(statement: ast.AST) -> bool:
    return isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant) \
        and isinstance(statement.value.value, str)


def analyse_source(source: bytes, module: str, is_package: bool = False) -> SourceAnalysis:
    """The :class:`SourceAnalysis` of the maresim ``module`` whose text is ``source``.

    The digest is of the syntax tree with every string statement taken out (docstrings, attribute
    docstrings: they compile to nothing), dumped without line numbers: a comment, a docstring or a blank
    line leaves it as it is, any change to what the code does (a constant, a name, an operator) changes it.
    A from-import counts its module, the names it takes (which may be modules) and the packages between.
    """
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    names, compiling = set(), bool(_SPELLED_COMPILING.search(source))
    for node in [tree, *_statements(tree.body)]:
        body = getattr(node, "body", None)
        if isinstance(body, list):
            body[:] = [statement for statement in body if not _is_string_statement(statement)]
        if isinstance(node, ast.ImportFrom):
            base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]) if node.level else ""
            imported = ".".join(part for part in (base, node.module) if part)
            taken = {alias.name for alias in node.names}
            if (imported == "maresim.compiled" or imported.split(".")[0] == "numba") and taken & COMPILING_NAMES:
                compiling = True
            names |= {imported} | {f"{imported}.{name}" for name in taken}
        elif isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
    within = {".".join(name.split(".")[:end]) for name in names if name.split(".")[0] == "maresim"
              for end in range(2, len(name.split(".")) + 1)}
    digest = hashlib.sha256(ast.dump(tree).encode()).hexdigest()
    return SourceAnalysis(digest, compiling, tuple(sorted(within)))


def module_of(file: Path, package: Path = PACKAGE) -> str:
    """The dotted name of the module whose source is ``file`` in ``package`` (maresim's folder)."""
    return ".".join(file.relative_to(package.parent).with_suffix("").parts).removesuffix(".__init__")


@functools.lru_cache(maxsize=1)
def _analyser() -> str:
    """What the kept digests were worked out by: this file and the Python version (its syntax trees)."""
    return hashlib.sha256(Path(__file__).read_bytes() + repr(sys.version_info[:2]).encode()).hexdigest()


def _analyses(package: Path, digests_folder: str | None) -> dict[Path, SourceAnalysis]:
    """The analysis of every file of ``package`` (maresim's folder): from DIGESTS_FILE in ``digests_folder`` for
    the files whose content it knows (keyed by the SHA-256 of their path and content; the whole file only if the
    same :func:`_analyser` wrote it), parsed for the others; the file is rewritten when some were parsed (where
    it cannot be, nothing is kept)."""
    known: dict = {}
    memo = Path(digests_folder) / DIGESTS_FILE if digests_folder else None
    analyser = _analyser()
    if memo is not None:
        try:
            kept = json.loads(memo.read_text())
            known = kept["files"] if kept.get("analyser") == analyser else {}
        except (OSError, ValueError, KeyError, AttributeError):
            known = {}
    analyses, keys, parsed = {}, {}, False
    for file in sorted(package.rglob("*.py")):
        relative = file.relative_to(package.parent)
        source = file.read_bytes()
        key = hashlib.sha256(str(relative).encode() + b"\0" + source).hexdigest()
        try:
            digest, compiling, imports = known[key]
            analyses[file] = SourceAnalysis(str(digest), bool(compiling), tuple(map(str, imports)))
        except (KeyError, TypeError, ValueError):
            analyses[file] = analyse_source(source, module_of(file, package), file.name == "__init__.py")
            parsed = True
        keys[key] = analyses[file]
    if memo is not None and parsed:
        try:
            written = memo.with_name(f"{memo.name}.{os.getpid()}.tmp")
            written.write_text(json.dumps({"analyser": analyser,
                                           "files": {key: list(analysis) for key, analysis in keys.items()}}))
            os.replace(written, memo)
        except OSError:
            pass
    return analyses


def compiled_sources(package: Path = PACKAGE,
                     analyses: dict[Path, SourceAnalysis] | None = None) -> tuple[Path, ...]:
    """The files of ``package`` (maresim's folder; their ``analyses``) that compiled code can read: every module that defines compiled code, every
    maresim module those import, and so on. A kernel compiles in the module-level values it reads (a layout
    offset, a mode code of a registry, a generated switch), and those are computed by the modules it imports."""
    analyses = _analyses(package, None) if analyses is None else analyses
    files = {module_of(file, package): file for file in analyses}
    found: set[Path] = set()
    pending = [file for file, analysis in analyses.items() if analysis.compiling]
    while pending:
        file = pending.pop()
        if file not in found:
            found.add(file)
            pending.extend(files[module] for module in analyses[file].imports if module in files)
    return tuple(sorted(found))


def package_stamp(package: Path, digests_folder: str | None = None) -> str:
    """SHA-256 of the names and digests (:func:`analyse_source`) of the :func:`compiled_sources` of ``package``
    (maresim's folder), the same whatever ``digests_folder`` (where the digests are kept, DIGESTS_FILE)."""
    analyses = _analyses(package, digests_folder)
    digest = hashlib.sha256()
    for file in compiled_sources(package, analyses):
        digest.update(f"{file.relative_to(package)}\0{analyses[file].digest}\0".encode())
    return digest.hexdigest()


_STAMP: list[str] = []


def source_stamp(digests_folder: str | None = None) -> str:
    """maresim's :func:`package_stamp`, the cache's freshness stamp (worked out once a process)."""
    if not _STAMP:
        _STAMP.append(package_stamp(PACKAGE, digests_folder))
    return _STAMP[0]


def code_object_key(function) -> str:
    """A digest of what ``function``'s compiled Python code does (its bytecode, names and constants, nested
    code included), not of where it is: no line numbers, file name or docstring."""
    def key(value):
        if isinstance(value, CodeType):
            return ("code", value.co_code, value.co_names, value.co_varnames, value.co_freevars, value.co_cellvars,
                    value.co_flags, value.co_argcount, value.co_posonlyargcount, value.co_kwonlyargcount,
                    value.co_exceptiontable, tuple(map(key, value.co_consts)))
        if isinstance(value, (frozenset, set)):  # its order follows string hashing, which changes by process
            return (type(value).__name__, tuple(sorted(map(repr, map(key, value)))))
        if isinstance(value, tuple):
            return ("tuple", tuple(map(key, value)))
        return (type(value).__name__, repr(value))

    code = function.__code__
    if function.__doc__ is not None and code.co_consts and code.co_consts[0] == function.__doc__:
        code = code.replace(co_consts=(None, *code.co_consts[1:]))
    return hashlib.sha256(repr(key(code)).encode()).hexdigest()[:16]


class _PackageStamp:
    """A cache locator for maresim's own kernels whose freshness is :func:`source_stamp`, and whose files are
    named by :func:`code_object_key` instead of numba's line number (so that a comment above a kernel does
    not move it to a new, empty, cache file)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._code_key = code_object_key(py_func)

    def get_source_stamp(self):
        return source_stamp(self.get_cache_path())

    def get_disambiguator(self):
        return self._code_key

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(PACKAGE):
            return None
        return super().from_function(py_func, py_file)


def _numba(name: str):
    """A class of numba's caching module by its name (numba 0.59 spelled them with a leading underscore)."""
    return getattr(caching, name, None) or getattr(caching, "_" + name)


# Ahead of numba's own locators: a user-given NUMBA_CACHE_DIR, else the user's cache folder (numba's
# ~/.cache/numba on Linux), not the installed package (which may be read-only), else beside the source.
_LOCATORS = [type(f"Maresim{name}", (_PackageStamp, _numba(name)), {})
             for name in ("UserProvidedCacheLocator", "UserWideCacheLocator", "InTreeCacheLocator")]
_numba("CacheImpl")._locator_classes[:0] = _LOCATORS


def _saved_under_lock(save):
    """numba's ``IndexDataCacheFile.save`` under an exclusive lock of the cache folder: of its SAVE_LOCK_FILE,
    one file a folder however many kernels it caches (the index itself cannot be locked: numba replaces it
    with a new file on every save, so two processes could each lock a different one).

    numba reads the index, picks the first free data file name, writes the index, then the data, with no lock:
    two processes compiling two signatures of one kernel at once (a sweep's workers on a cold cache) can both
    pick ``name.1.nbc``, and the index can end up naming for one signature the other's machine code, which a
    later process would load and run on the wrong argument types (measured: 2 processes saving 100 keys each,
    2 to 5 keys loaded another key's data in each of three tries). Under the lock one save follows the other.
    Where no lock can be taken (a file system without flock), the save goes ahead as numba's own.
    """
    import fcntl

    @functools.wraps(save)
    def locked(self, key, data):
        try:
            handle = open(os.path.join(os.path.dirname(self._index_path), SAVE_LOCK_FILE), "a+b")
        except OSError:
            return save(self, key, data)
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX)
            except OSError:
                pass
            return save(self, key, data)

    locked.maresim_locked = True
    return locked


if sys.platform != "win32" and not getattr(caching.IndexDataCacheFile.save, "maresim_locked", False):
    caching.IndexDataCacheFile.save = _saved_under_lock(caching.IndexDataCacheFile.save)

#: About how long compiling every kernel takes on an empty cache, as the first `maresim run` does it, in two
#: processes (maresim.sim.parallel_compile), on an otherwise idle 2-core machine (s), for that run's message.
#: Measured by `maresim bench --cold` on an idle 2-core AMD EPYC (2026-12-25, the tour's loop, without the LBL and
#: USBL blocks): 23.2-23.7 s of wall, 40 s of CPU in both processes (37 s with those blocks compiled too).
COLD_COMPILE_SECONDS = 23.0
#: The options of every kernel. No C-callable wrapper (no_cfunc_wrapper): numba builds one for each function it
#: compiles, for calls through a function pointer, which maresim never makes (its switches are written out,
#: generated_switch); leaving them out saved about 5 s of a cold compile's 42 s of CPU.
_OPTIONS = dict(error_model="numpy", no_cfunc_wrapper=True)


def _compiler(**options):
    """numba's njit with the cache, or without it where no cache folder can be written (then every
    process compiles again, but still runs)."""
    def decorate(function):
        try:
            return njit(cache=True, **_OPTIONS, **options)(function)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            return njit(**_OPTIONS, **options)(function)

    return decorate


# forceinline is inherited by what a kernel calls unless set: a plain kernel says False, so that it stays a call
# whichever caller compiles it first.
kernel = _compiler(forceinline=False)
#: A kernel that releases the GIL while it runs, so that a thread (the streamed log's writer) works beside it.
released_kernel = _compiler(nogil=True, forceinline=False)


def _typed_without_literals(decorate):
    """``decorate`` (a kernel factory) whose kernels are compiled once for the types of their arguments where
    compiled code calls them, not once more for every constant a caller passes: numba types a constant argument
    as a literal (``Literal[int](2)``) and compiles a version of the kernel for each, which for a kernel LLVM
    inlines into its callers buys nothing (the constant folds there all the same) and costs a compile each
    (some ten of them in the closed loop)."""
    def decorated(function):
        dispatcher = decorate(function)
        typed = getattr(dispatcher, "get_call_template", None)
        if typed is None:  # NUMBA_DISABLE_JIT: the plain Python function
            return dispatcher

        def get_call_template(args, kws):
            return typed(tuple(map(types.unliteral, args)), {key: types.unliteral(value) for key, value in kws.items()})

        dispatcher.get_call_template = get_call_template
        return dispatcher

    return decorated


#: A kernel that LLVM inlines into every caller (the module's docstring says why not numba's inline="always"),
#: compiled once for its argument types (_typed_without_literals).
inline_kernel = _typed_without_literals(_compiler(forceinline=True))


def is_cached(dispatcher) -> bool:
    """Whether the cache holds a fresh compiled version of ``dispatcher`` (a kernel): its index loads and
    is not stale. False where there is no cache, or numba's caching does not look as this expects."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 (numba's private caching objects: any surprise means "not known cached")
        return False


class _Typed(FunctionPass):
    """The last pass of type_only's pipeline: typing is done (the compile's result is the type map)."""

    _name = "maresim_typed"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        state.cr = state.typemap
        return False


register_pass(mutates_CFG=False, analysis_only=True)(_Typed)


class _TypingOnly(CompilerBase):
    """numba's nopython pipeline up to and with its typed passes, without lowering."""

    def define_pipelines(self):
        pipeline = PassManager("maresim typing only")
        for part in (DefaultPassBuilder.define_untyped_pipeline(self.state),
                     DefaultPassBuilder.define_typed_pipeline(self.state)):
            pipeline.passes.extend(part.passes)
        pipeline.add_pass(_Typed, "typing done")
        pipeline.finalize()
        return [pipeline]


def type_only(function, argument_types: tuple) -> None:
    """Type the Python ``function`` as a kernel for ``argument_types`` (numba types), without compiling it.

    Typing a call of a kernel compiles that kernel for the call's argument types (numba compiles what it calls
    while it types), and caches it: this compiles, into the cache, every kernel ``function`` calls, as a kernel
    calling them in the same way would, at the cost of typing ``function`` alone (its own lowering and machine
    code, a closed loop's prologue: about 2 s, are left out). maresim.sim.parallel_compile's helper uses it.
    """
    target = cpu_target
    flags = Flags()
    target.options.parse_as_flags(flags, {"nopython": True, **_OPTIONS})
    with global_compiler_lock:
        target.typing_context.refresh()
        target.target_context.refresh()
        compile_extra(target.typing_context, target.target_context, function, args=tuple(argument_types),
                      return_type=None, flags=flags, locals={}, pipeline_class=_TypingOnly)


def can_cache(dispatcher) -> bool:
    """Whether ``dispatcher`` (a kernel) has an on-disk cache (numba found a folder it can write for it)."""
    cache = getattr(dispatcher, "_cache", None)
    return cache is not None and type(cache).__name__ != "NullCache"


def generated_switch(name: str, kernels: tuple, arguments: tuple[str, ...], inline: bool = False):
    """A compiled ``name(code, *arguments)`` returning ``kernels[code](*arguments)``: the integer switch of
    a registry, written out as ``if code == 0: ...`` so that the loop holds no function values. ``inline``:
    inlined into its callers (as inline_kernel), for switches of small kernels called on every tick;
    otherwise a function its callers call.

    Its source is generated, so it has no file for numba's cache: it is compiled into its (cached) callers,
    whose freshness covers the registry's modules (compiled_sources). A code outside the registry gets
    the last kernel's result; the mission loader never produces one.

    The switch calls its kernels as their callers would: an inline kernel's body is inlined into it by
    LLVM, a plain kernel stays a call.
    """
    listed = ", ".join(arguments)
    lines = [f"def {name}(code, {listed}):"]
    for code in range(len(kernels) - 1):
        lines += [f"    if code == {code}:", f"        return kernel_{code}({listed})"]
    lines.append(f"    return kernel_{len(kernels) - 1}({listed})")
    namespace = {f"kernel_{code}": function for code, function in enumerate(kernels)}
    exec(compile("\n".join(lines), f"<maresim switch {name}>", "exec"), namespace)
    return njit(**_OPTIONS, forceinline=inline)(namespace[name])


def view(array, start, shape):
    """The ``shape`` (an int, or a tuple of ints) C-ordered view of the 1-D contiguous ``array`` from
    ``start``: ``array[start:start + size].reshape(shape)``, as plain Python runs it (NUMBA_DISABLE_JIT).

    Compiled, it is built in place (the data pointer moved, the shape and strides set): numba's reshape
    calls out to a helper and checks the shape, about 30 ns a view, which run_ticks paid for some thirty
    views on every call (each control period of a Simulation stepped from Python). Nothing is checked:
    the caller's layout must fit in ``array``.

    The view borrows ``array``'s memory: it holds no reference on it, so neither it nor any view of it takes
    and drops a reference count (an atomic operation, some seventy of them a call of run_ticks). It must not
    outlive ``array``: use it within the kernel that holds ``array`` (and the calls it makes), never return it
    to Python or keep it.
    """
    size = shape if isinstance(shape, int) else math.prod(shape)
    return array[start:start + size].reshape(shape)


def _view_signature(array, start, shape):
    if not (isinstance(array, types.Array) and array.ndim == 1 and array.layout == "C"
            and isinstance(start, (types.Integer, types.IntEnumMember))):  # an offset: an int or a Fields member
        return None
    if isinstance(shape, types.Integer):
        return types.Array(array.dtype, 1, "C")(array, types.intp, types.intp)
    if isinstance(shape, types.BaseTuple) and len(shape.types) > 0 \
            and all(isinstance(part, types.Integer) for part in shape.types):
        ndim = len(shape.types)
        return types.Array(array.dtype, ndim, "C")(array, types.intp, types.UniTuple(types.intp, ndim))
    return None


@intrinsic
def _view(typingctx, array, start, shape):
    signature = _view_signature(array, start, shape)
    if signature is None:
        return None

    def codegen(context, builder, signature, args):
        array_type, result_type = signature.args[0], signature.return_type
        source = make_array(array_type)(context, builder, args[0])
        ndim = result_type.ndim
        dims = [args[2]] if ndim == 1 else [builder.extract_value(args[2], i) for i in range(ndim)]
        stride = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(array_type.dtype)))
        strides = []
        for dim in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, dim)
        result = make_array(result_type)(context, builder)
        populate_array(result, data=builder.gep(source.data, [args[1]]), shape=cgutils.pack_array(builder, dims),
                       strides=cgutils.pack_array(builder, strides), itemsize=source.itemsize,
                       meminfo=cgutils.get_null_value(source.meminfo.type),
                       parent=cgutils.get_null_value(source.parent.type))  # borrowed: no reference to count
        return impl_ret_untracked(context, builder, result_type, result._getvalue())

    return signature, codegen


@overload(view, inline="always")
def _view_overload(array, start, shape):
    if _view_signature(array, start, shape) is None:
        return None
    return lambda array, start, shape: _view(array, start, shape)
