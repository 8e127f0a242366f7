"""The one place where the compilation options of maresim's kernels are set.

``kernel`` is numba's ``njit`` with an on-disk cache (so a second process starts warm), numpy's
floating-point error model (no Python-style checks on every division, which the kernels guard
themselves where it matters), and no fast-math: arithmetic follows the source exactly, so results are
bit-for-bit the same from one process to the next (a reassociated loop may be vectorised differently
with the alignment of its arrays) and symmetric manoeuvres stay symmetric (a fused multiply-add turns
0.1 * f - 0.1 * f into a round-off residue that the open-loop yaw instability then grows).

``inline_kernel`` is the same, inlined into its callers at numba's level. The small kernels that
receive array views (a row of a workspace, a slice of the state) use it: a view passed into a call
that stays a call costs a reference count on every tick, which was most of the time of a plant step.

The cache is kept fresh by the source of every module compiled code can read, not only the kernel's
own file: numba alone would reuse a cached closed loop after a constant it compiled in (a layout
offset, a mode code of the generated dispatch) changed in another module, and fly the old code.
"""

from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path

from numba import njit, types
from numba.core import caching, cgutils
from numba.core.imputils import impl_ret_untracked
from numba.extending import intrinsic, overload
from numba.np.arrayobj import make_array, populate_array

PACKAGE = Path(__file__).resolve().parent
#: The parts of maresim whose source compiled code reads: the layers from ``sim`` down (README,
#: tests/test_layers.py) and the foundations they stand on. tests/test_compiled.py checks that every
#: module defining a kernel, and everything it imports, is among them.
COMPILED_SOURCES = ("model", "sensing", "navigation", "control", "guidance", "sim", "compiled.py", "layout.py",
                    "errors.py", "validation.py", "output_folder.py")


@functools.lru_cache(maxsize=1)
def source_stamp() -> str:
    """SHA-256 of the files of COMPILED_SOURCES (names and contents): the cache's freshness stamp."""
    digest = hashlib.sha256()
    for part in COMPILED_SOURCES:
        path = PACKAGE / part
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            digest.update(str(file.relative_to(PACKAGE)).encode() + b"\0" + file.read_bytes() + b"\0")
    return digest.hexdigest()


class _PackageStamp:
    """A cache locator for maresim's own kernels whose freshness is :func:`source_stamp`."""

    def get_source_stamp(self):
        return source_stamp()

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

#: About how long compiling every kernel takes on an empty cache (s; `maresim bench --cold` on a 2-core AMD
#: EPYC), for the message of the first run.
COLD_COMPILE_SECONDS = 50.0
_OPTIONS = dict(cache=True, error_model="numpy")


def _compiler(**options):
    """numba's njit with the cache, or without it where no cache folder can be written (then every
    process compiles again, but still runs)."""
    def decorate(function):
        try:
            return njit(**_OPTIONS, **options)(function)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            return njit(error_model="numpy", **options)(function)

    return decorate


kernel = _compiler()
#: A kernel that releases the GIL while it runs, so that a thread (the streamed log's writer) works beside it.
released_kernel = _compiler(nogil=True)
inline_kernel = _compiler(inline="always")


def is_cached(dispatcher) -> bool:
    """Whether the cache holds a fresh compiled version of ``dispatcher`` (a kernel): its index loads and
    is not stale. False where there is no cache, or numba's caching does not look as this expects."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 (numba's private caching objects: any surprise means "not known cached")
        return False


def generated_switch(name: str, kernels: tuple, arguments: tuple[str, ...], inline: bool = False):
    """A compiled ``name(code, *arguments)`` returning ``kernels[code](*arguments)``: the integer switch of
    a registry, written out as ``if code == 0: ...`` so that the loop holds no function values. ``inline``:
    inlined into its callers (as inline_kernel), for switches of small kernels called on every tick.

    Its source is generated, so it has no file for numba's cache: it is compiled into its (cached) callers,
    whose freshness covers the registry's modules (COMPILED_SOURCES). A code outside the registry gets
    the last kernel's result; the mission loader never produces one.
    """
    listed = ", ".join(arguments)
    lines = [f"def {name}(code, {listed}):"]
    for code in range(len(kernels) - 1):
        lines += [f"    if code == {code}:", f"        return kernel_{code}({listed})"]
    lines.append(f"    return kernel_{len(kernels) - 1}({listed})")
    namespace = {f"kernel_{code}": function for code, function in enumerate(kernels)}
    exec(compile("\n".join(lines), f"<maresim switch {name}>", "exec"), namespace)
    return njit(error_model="numpy", inline="always" if inline else "never")(namespace[name])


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
            and isinstance(start, types.Integer)):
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
