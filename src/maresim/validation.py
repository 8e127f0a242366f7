"""Validation at the file boundary: TOML reading, typed fields, overrides and plain-language errors.

Every input file (vehicle, mission, dispersion) is read into a ``dict`` by :func:`read_toml`,
optionally changed by :func:`apply_overrides`, and validated into frozen pydantic dataclasses by
:func:`validate_into`. Problems become one :class:`~maresim.errors.InputError` that lists each
problem as ``key.path = value: rule``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import BeforeValidator, ConfigDict, TypeAdapter, ValidationError

from .errors import InputError, describe_value

T = TypeVar("T")

#: Configuration shared by every file-backed parameter record: unknown keys are errors.
RECORD_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False)


def _finite_number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError("must be a number")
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


def read_toml(path: Path, kind: str = "TOML file") -> dict[str, Any]:
    """Read a TOML file (a ``kind`` of file, for messages); a missing file, a folder, text that is not
    UTF-8 or a syntax error is an :class:`InputError`."""
    if Path(path).is_dir():
        raise InputError([f"is a folder, not a {kind}"], source=str(path))
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise InputError(["file not found"], source=str(path)) from None
    except UnicodeDecodeError:
        raise InputError(["not valid TOML: the file is not UTF-8 text"], source=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError([f"not valid TOML: {exc}"], source=str(path)) from None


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
