"""Validation at the file boundary: TOML reading, typed fields, overrides and plain-language errors.

Every input file (vehicle, gains, mission, dispersion) is read into a ``dict`` by :func:`read_toml`,
optionally changed by :func:`apply_overrides`, and validated into frozen pydantic dataclasses by
:func:`validate_into`. Problems become one :class:`~maresim.errors.InputError` that lists each
problem as ``key.path = value: rule``. The limits on files and the plausible ranges shared by the
file kinds are declared here and explained in ``docs/limits.md``.
"""

from __future__ import annotations

import ast
import codecs
import copy
import dataclasses
import errno
import math
import sys
import os
import re
import stat
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
from pydantic import AfterValidator, BeforeValidator, ConfigDict, Field, Strict, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as _pydantic_dataclass

from .errors import InputError, describe_value

T = TypeVar("T")

#: Configuration shared by every file-backed parameter record: unknown keys are errors.
RECORD_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False)

#: The largest input file read (bytes). The shipped files are a few kB; anything near this is a log,
#: a device or a generated mistake, and is refused before it is read.
MAX_FILE_BYTES = 1 << 20
#: The deepest nesting of tables, arrays and dotted keys accepted. The shipped files nest 3 deep; the
#: TOML reader recurses on arrays and inline tables and is quadratic in the parts of a dotted key.
MAX_NESTING = 64

#: Plausible bounds shared by vehicle, gains and mission files (reasons in docs/limits.md).
SPEED_LIMIT = 20.0  # m/s: no AUV goes faster through the water
DISTANCE_LIMIT = 100_000.0  # m: a mission's points lie within 100 km of its origin
DEPTH_LIMIT = 11_000.0  # m: the deepest ocean


def _finite_number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError("must be a number")
    if isinstance(value, int) and not abs(value) <= sys.float_info.max:
        raise ValueError(f"must be a finite number (this whole number is beyond a float's range, "
                         f"{sys.float_info.max:.4g})")
    if not math.isfinite(value):
        raise ValueError("must be a finite number (not nan or inf)")
    return float(value)


def _vector_of(length: int):
    def check(value: Any) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise ValueError(f"must be a list of {length} numbers")
        return tuple(_finite_number(item) for item in value)

    return check


def _matrix3(value: Any) -> tuple[tuple[float, float, float], ...]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ValueError("must be a 3x3 matrix (a list of 3 rows of 3 numbers)")
    return tuple(_vector_of(3)(row) for row in value)


#: A finite real number (ints accepted, booleans and strings refused).
Real = Annotated[float, BeforeValidator(_finite_number)]
#: Three finite numbers, as a tuple.
Vector3 = Annotated[tuple[float, float, float], BeforeValidator(_vector_of(3))]
#: Two finite numbers, as a tuple.
Vector2 = Annotated[tuple[float, float], BeforeValidator(_vector_of(2))]
#: A 3x3 matrix of finite numbers, as a tuple of rows.
Matrix3 = Annotated[tuple[tuple[float, float, float], ...], BeforeValidator(_matrix3)]


def not_blank(value: str) -> str:
    if not value.strip():
        raise ValueError("must not be empty")
    return value


#: A string with something in it besides spaces.
Text = Annotated[str, AfterValidator(not_blank)]
#: A number > 0.
Positive = Annotated[Real, Field(gt=0)]
#: true or false, nothing else (no 1, no "yes").
Flag = Annotated[bool, Strict()]

#: The decorator of every file-backed parameter record: frozen, keyword-only, unknown keys refused.
record = _pydantic_dataclass(frozen=True, slots=True, kw_only=True, config=RECORD_CONFIG)


def _bound(value: float) -> str:
    """A range's bound for a person: whole numbers in full with thousands separators (2,592,000, not
    2.592e+06), others in their shortest form."""
    if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
        return f"{int(value):,}"
    return f"{value:,g}"


@dataclasses.dataclass(frozen=True, slots=True)
class Range:
    """A plausible interval of a quantity: bounds, unit, and why (the reasons are in docs/limits.md)."""

    low: float
    high: float
    unit: str
    why: str
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return bool(above and below)  # NaN is in no range

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return (f"{'(' if self.low_open else '['}{_bound(self.low)}, {_bound(self.high)}"
                f"{')' if self.high_open else ']'}{unit}")

    def problem(self, key: str, value: float) -> str | None:
        """``key = value: must be in [low, high] unit (why)``, or None when ``value`` is in the range."""
        return None if value in self else f"{key} = {value!r}: must be in {self} ({self.why})"


# --- reading a TOML file ---------------------------------------------------------------------------

_FILE_TYPES = (
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _read_bounded(path: Path, kind: str) -> bytes:
    """The bytes of a regular file of at most MAX_FILE_BYTES, refusing anything else before reading.

    The file is opened without blocking (a FIFO with no writer would otherwise hang), checked with
    fstat, and read up to one byte past the limit (files like those of /proc report a size of 0).
    """
    source = str(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        handle = os.open(path, flags)
    except FileNotFoundError:
        if os.path.islink(path):
            raise InputError([f"is a symbolic link to a missing file ({os.readlink(path)})"], source=source) from None
        raise InputError(["file not found"], source=source) from None
    except IsADirectoryError:
        raise InputError([f"is a folder, not a {kind}"], source=source) from None
    except ValueError:  # a NUL character in the path
        raise InputError(["cannot be opened: the path contains a NUL character"], source=source) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(["is a symbolic link loop (following it never reaches a file)"], source=source) from None
        raise InputError([f"cannot be opened: {(exc.strerror or str(exc)).lower()}"], source=source) from None
    try:
        info = os.fstat(handle)
        if stat.S_ISDIR(info.st_mode):
            raise InputError([f"is a folder, not a {kind}"], source=source)
        if not stat.S_ISREG(info.st_mode):
            what = next((name for test, name in _FILE_TYPES if test(info.st_mode)), "not a regular file")
            raise InputError([f"is {what}: a {kind} must be a regular file"], source=source)
        too_big = f"a {kind} may be at most {MAX_FILE_BYTES:,} bytes (1 MiB; see docs/limits.md)"
        if info.st_size > MAX_FILE_BYTES:
            raise InputError([f"is {info.st_size:,} bytes: {too_big}"], source=source)
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(handle, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_FILE_BYTES:
            raise InputError([f"is more than {MAX_FILE_BYTES:,} bytes: {too_big}"], source=source)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError([f"cannot be read: {(exc.strerror or str(exc)).lower()}"], source=source) from None
    finally:
        os.close(handle)


def _decode(raw: bytes, source: str) -> str:
    """UTF-8 text; a leading byte-order mark is accepted (Windows editors write one) and dropped."""
    if raw.startswith(codecs.BOM_UTF8):
        raw = raw[len(codecs.BOM_UTF8):]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError([f"not valid TOML: the file is not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line})"],
                         source=source) from None


# Strings and comments, so that brackets and dots inside them are not counted. A string is matched
# with its opening quote in a group (kept as a one-character placeholder); a comment has no group.
_STRINGS_AND_COMMENTS = re.compile(
    r'(")""(?:[^"\\]|\\[\s\S]|"(?!""))*+"""(?:""?)?'  # multi-line basic (it may end in up to 2 more quotes)
    r"|(')''[\s\S]*?'''(?:''?)?"  # multi-line literal
    r'|(")(?:[^"\\\n]|\\.)*+"'  # basic
    r"|(')[^'\n]*+'"  # literal
    r"|#[^\n]*+"  # comment
)
# A chain of dots between key parts (``a.b.c`` has two; a float has one).
_DOTTED = re.compile(r"\.(?:[ \t]*+[^\s.\[\]{}=,#]++[ \t]*+\.)*+")
_BRACKETS = re.compile(r"[\[\]{}]")


def _too_deep(what: str, line: int | None = None) -> str:
    where = f" (line {line})" if line is not None else ""
    return (f"{what}{where}: at most {MAX_NESTING} levels of tables, arrays and dotted keys are accepted "
            f"(see docs/limits.md)")


def _nesting_problem(text: str) -> str | None:
    """Arrays and inline tables nested, or key parts chained, deeper than MAX_NESTING, from the raw text.

    A scan, not a parse: strings and comments are blanked by one regular expression, brackets and
    braces counted with numpy, dot chains found by another expression; a hostile file is refused in
    milliseconds, before tomllib (recursive on arrays, quadratic on dotted keys) sees it.
    """
    stripped = _STRINGS_AND_COMMENTS.sub(r"\1\2\3\4", text)
    codes = np.frombuffer(stripped.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    opens = (codes == ord("[")) | (codes == ord("{"))
    closes = (codes == ord("]")) | (codes == ord("}"))
    depth = np.cumsum(opens.astype(np.int64) - closes.astype(np.int64))
    deepest = int(depth.max()) if depth.size else 0
    if deepest > MAX_NESTING:
        return _too_deep(f"arrays or tables are nested {deepest:,} deep", _line_of_depth(text, MAX_NESTING + 1))
    longest = max((chain.count(".") for chain in _DOTTED.findall(stripped) if len(chain) > MAX_NESTING), default=0)
    if longest + 1 > MAX_NESTING:
        return _too_deep(f"a key has {longest + 1:,} dotted parts")
    return None


def _line_of_depth(text: str, depth: int) -> int | None:
    """The line where the bracket depth first reaches ``depth`` (only when refusing: slower, exact lines)."""
    stripped = _STRINGS_AND_COMMENTS.sub(lambda m: "" if m.group(0)[0] == "#" else "x" + "\n" * m.group(0).count("\n"),
                                         text)
    level = 0
    for match in _BRACKETS.finditer(stripped):
        level += 1 if match.group(0) in "[{" else -1
        if level >= depth:
            return stripped.count("\n", 0, match.start()) + 1
    return None


def _data_depth(data: Any) -> int:
    """How deep tables and arrays nest in parsed data (the top-level table is level 0), without recursion."""
    deepest = 0
    stack = [(data, 0)]
    while stack and deepest <= MAX_NESTING:
        node, level = stack.pop()
        deepest = max(deepest, level)
        children = node.values() if isinstance(node, dict) else node
        stack.extend((child, level + 1) for child in children if isinstance(child, (dict, list)))
    return deepest


_POSITION = re.compile(r"\(at line (\d+), column \d+\)|\(at end of document\)")
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')"""
_KEY = rf"{_KEY_PART}(?:[ \t]*\.[ \t]*{_KEY_PART})*"
_KEY_LINE = re.compile(rf"[ \t]*({_KEY})[ \t]*=")
_HEADER_LINE = re.compile(rf"[ \t]*(\[\[?)[ \t]*({_KEY})[ \t]*\]")


def _toml_problem(exc: tomllib.TOMLDecodeError, text: str) -> str:
    """tomllib's message, with the key named where tomllib only says "Cannot overwrite a value".

    tomllib gives the position where the second value ends; the key is taken from the text of the
    statement that ends there (the nearest line above it that assigns a key), its table from the
    nearest table header above that.
    """
    message = str(exc)
    if message.startswith("Cannot declare ("):
        declared, _, rest = message[len("Cannot declare "):].partition(" twice")
        try:
            parts = ast.literal_eval(declared)
        except (SyntaxError, ValueError):
            return message
        return f"the table [{'.'.join(parts)}] is declared twice{rest}"
    if not message.startswith("Cannot overwrite a value"):
        return message
    lines = text.splitlines()
    position = _POSITION.search(message)
    line = int(position.group(1)) if position and position.group(1) else len(lines)
    header = _HEADER_LINE.match(lines[line - 1]) if 0 < line <= len(lines) else None
    if header:
        return f"the key {header.group(2)!r} is given twice (line {line} declares a table where it already has a value)"
    for index in range(min(line, len(lines)) - 1, -1, -1):
        key = _KEY_LINE.match(lines[index])
        if key:
            table = next((m for m in map(_HEADER_LINE.match, reversed(lines[:index])) if m), None)
            where = f" in {table.group(1)}{table.group(2)}{']' * len(table.group(1))}" if table else ""
            return f"the key {key.group(1)!r} is given twice{where} (line {index + 1})"
    return message


def read_toml(path: Path, kind: str = "TOML file") -> dict[str, Any]:
    """Read a TOML file (a ``kind`` of file, for messages) within the limits of docs/limits.md.

    A missing file, a folder, a FIFO or device, a symbolic link loop, a file above MAX_FILE_BYTES,
    text that is not UTF-8, nesting deeper than MAX_NESTING or a syntax error is an :class:`InputError`.
    """
    source = str(path)
    text = _decode(_read_bounded(Path(path), kind), source)
    problem = _nesting_problem(text)
    if problem is None:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError([f"not valid TOML: {_toml_problem(exc, text)}"], source=source) from None
        except RecursionError:  # the scan should have refused it first; never let it escape
            problem = _too_deep("nesting too deep to read")
        else:
            if _data_depth(data) <= MAX_NESTING:
                return data
            problem = _too_deep(f"tables and arrays are nested more than {MAX_NESTING} deep")
    raise InputError([problem], source=source)


_PATH_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_key_path(key_path: str) -> list[str | int]:
    """Split ``"thrusters[2].max_force"`` into ``["thrusters", 2, "max_force"]``."""
    parts: list[str | int] = []
    for name, index in _PATH_PART.findall(key_path):
        parts.append(int(index) if index else name)
    if not parts:
        raise InputError([f"override key {key_path!r} is empty"])
    return parts


def format_key_path(parts: typing.Sequence[str | int]) -> str:
    """Join ``["legs", 2, "radius"]`` into ``"legs[2].radius"``."""
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text or "(top level)"


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any] | None, source: str) -> dict[str, Any]:
    """Return a copy of ``data`` with each ``"key.path": value`` of ``overrides`` set.

    The key must name an existing entry (a new key would only be refused later as unknown, and a
    typo in an override must not pass silently).
    """
    result = copy.deepcopy(data)
    for key_path, value in (overrides or {}).items():
        parts = parse_key_path(key_path)
        node: Any = result
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            present = (isinstance(node, dict) and isinstance(part, str) and part in node) or (
                isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
            )
            if not present:
                where = format_key_path(parts[: depth + 1])
                raise InputError([f"override {key_path!r}: {where} does not exist in the file"], source=source)
            if last:
                node[part] = value
            else:
                node = node[part]
    return result


def _record_type(annotation: Any) -> Any:
    """The dataclass behind an annotation (unwrapping Annotated, Optional, tuple[X, ...], list[X])."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _record_type(typing.get_args(annotation)[0])
    if origin in (list, tuple, typing.Union) or str(origin) == "<class 'types.UnionType'>":
        for arg in typing.get_args(annotation):
            found = _record_type(arg)
            if found is not None:
                return found
        return None
    return annotation if dataclasses.is_dataclass(annotation) else None


def _allowed_keys(root: type, loc: tuple[Any, ...]) -> list[str] | None:
    record: Any = root
    for part in loc:
        if isinstance(part, int):
            continue
        if record is None or not dataclasses.is_dataclass(record):
            return None
        fields = {f.name: f for f in dataclasses.fields(record)}
        if part not in fields:
            return None
        record = _record_type(typing.get_type_hints(record, include_extras=True)[part])
    if record is None or not dataclasses.is_dataclass(record):
        return None
    return [f.name for f in dataclasses.fields(record)]


_PYDANTIC_RULES = {
    "missing": "missing (required)",
    "missing_keyword_argument": "missing (required)",
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "int_type": "must be a whole number",
    "string_type": "must be a string",
    "bool_type": "must be true or false",
    "list_type": "must be a list",
    "tuple_type": "must be a list",
    "dict_type": "must be a table",
    "dataclass_type": "must be a table",
    "finite_number": "must be a finite number (not nan or inf)",
}


def describe_error(error: dict[str, Any], root: type) -> str:
    """One pydantic error as ``key.path = value: rule`` (or ``key.path: unknown key (allowed here: ...)``)."""
    loc = tuple(error["loc"])
    kind = error["type"]
    key = format_key_path([p for p in loc if not (isinstance(p, str) and p.startswith("function-"))])
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        allowed = _allowed_keys(root, loc[:-1])
        hint = f" (allowed here: {', '.join(allowed)})" if allowed else ""
        return f"{key}: unknown key{hint}"
    if kind in ("missing", "missing_keyword_argument"):
        return f"{key}: missing (required)"
    ctx = error.get("ctx") or {}
    if kind == "value_error":
        rule = str(ctx.get("error", error["msg"]))
    elif kind == "greater_than":
        rule = f"must be > {ctx['gt']}"
    elif kind == "greater_than_equal":
        rule = f"must be >= {ctx['ge']}"
    elif kind == "less_than":
        rule = f"must be < {ctx['lt']}"
    elif kind == "less_than_equal":
        rule = f"must be <= {ctx['le']}"
    elif kind == "literal_error":
        rule = f"must be one of {ctx.get('expected')}"
    elif kind == "too_short":
        least = ctx.get("min_length")
        rule = f"must have at least {least} {'entry' if least == 1 else 'entries'}"
    else:
        rule = _PYDANTIC_RULES.get(kind, error["msg"])
    return f"{key} = {describe_value(error.get('input'))}: {rule}"


def validate_into(record_type: type[T], data: dict[str, Any], source: str) -> T:
    """Validate ``data`` into ``record_type``; every problem is listed in one :class:`InputError`."""
    try:
        return TypeAdapter(record_type).validate_python(data)
    except ValidationError as exc:
        problems = [describe_error(err, record_type) for err in exc.errors(include_url=False)]
        raise InputError(problems, source=source) from None


#: A point of a mission: within 100 km of its origin (checked by the loader and by the path modes).
COORDINATE = Range(-DISTANCE_LIMIT, DISTANCE_LIMIT, "m", "within 100 km of the mission's origin")
LINE_LENGTH = 0.1  # m: shorter than a tenth of the vehicle, a line has no direction worth following
#: Plausible ranges of the legs' quantities that the modes declare (control.mode.Mode.ranges).
RADIUS = Range(1.0, 10_000.0, "m", "from a turn the vehicle can fly to a circle within the 100 km of a mission")
TOLERANCE = Range(0.1, 10_000.0, "m", "from a tenth of a metre to the largest circle")
HEADING = Range(-360.0, 360.0, "deg", "at most one turn either way")
TURN_RATE = Range(-1.0, 1.0, "rad/s", "57 deg/s; no AUV turns or pitches faster")
