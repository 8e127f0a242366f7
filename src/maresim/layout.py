"""Declared layouts of the packed float vectors the compiled kernels read.

The kernels read their parameters, memory and log rows as flat float64 arrays at compile-time
offsets. The fields of one such vector are declared once, by name and width, in order, as a
:class:`Fields` class (an IntEnum written in the source, so editors and linters resolve
``vehicle[VehicleParams.MASS]``): each member is written with its width and its value is its offset,
generated from the declaration, so nobody types an offset. numba compiles an IntEnum member in as
a constant: the machine code is that of a literal offset (tests/test_named_offsets.py). A
:class:`Layout` (``Layout.of(name, fields)``) is the same declaration for Python: :meth:`Layout.pack`
builds a vector and checks that every field is given exactly once with its width, and
:meth:`Layout.view` reads one back by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import Any

import numpy as np


class Fields(IntEnum):
    """The fields of a packed vector, in order, each member written with its width::

        class VehicleParams(Fields):
            MASS = 1  # kg
            INERTIA = 9  # 3 x 3, row-major

    A member's value is its offset: the widths of the members before it, from :meth:`block_start`
    (0; a subclass for a block of a larger vector, such as a mode's fields in the leg row, returns
    where its block starts, and from :meth:`block_width` how many slots the block has). The width
    is ``member.width``. Why an IntEnum rather than a namedtuple: its members exist in the source
    for linters, are ints in Python (numpy indexes with them) and numba folds them as constants.
    """

    width: int

    def __new__(cls, width: int) -> Fields:
        if not isinstance(width, int) or isinstance(width, bool) or width < 1:
            raise ValueError(f"{cls.__name__}: every field needs a width >= 1, got {width!r}")
        start = cls.block_start()
        offset = start + sum(member.width for member in cls._member_map_.values())
        room = cls.block_width()
        if room is not None and offset + width > start + room:
            raise ValueError(f"{cls.__name__}: its fields need more than the {room} slots of its block")
        member = int.__new__(cls, offset)
        member._value_ = offset
        member.width = width
        return member

    @classmethod
    def block_start(cls) -> int:
        """Where the fields start in their vector (0: they are the vector)."""
        return 0

    @classmethod
    def block_width(cls) -> int | None:
        """How many slots the fields' block has (None: as many as they take)."""
        return None


class Layout:
    """The fields of a packed vector, in order: ``Layout("vehicle", MASS=1, INERTIA=9, ...)``.

    Field names are the names of the module constants that hold their offsets (upper case); a width
    is the number of consecutive slots the field takes (a 3x3 matrix: 9, row-major).
    """

    def __init__(self, name: str, /, **widths: int) -> None:
        self.name = name
        self.widths: dict[str, int] = {}
        self.offsets: dict[str, int] = {}
        offset = 0
        for field, width in widths.items():
            if not field.isupper() or not isinstance(width, int) or width < 1:
                raise ValueError(f"layout {name}: field {field!r} needs an upper-case name and a width >= 1")
            self.widths[field], self.offsets[field] = width, offset
            offset += width
        self.size = offset
        self.fields: type[Fields] | None = None  # the declaration, for a layout made by Layout.of

    @classmethod
    def of(cls, name: str, fields: type[Fields]) -> Layout:
        """The layout of the fields of ``fields`` (offsets from its block's start)."""
        layout = cls(name, **{member.name: member.width for member in fields})
        layout.fields = fields
        return layout

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {self.size} slots, {len(self.widths)} fields)"

    def slice(self, field: str) -> slice:
        """The slots of ``field``."""
        return slice(self.offsets[field], self.offsets[field] + self.widths[field])

    def pack(self, **values: Any) -> np.ndarray:
        """A vector with every field set from ``values`` (numbers, or sequences of the field's width).

        Every field must be given exactly once: a missing or unknown name, or a value of the wrong
        width, is a ValueError naming it.
        """
        missing = [field for field in self.widths if field not in values]
        unknown = [field for field in values if field not in self.widths]
        if missing or unknown:
            raise ValueError(f"layout {self.name}: missing fields {missing}, unknown fields {unknown}")
        vector = np.empty(self.size)
        for field, value in values.items():
            flat = np.asarray(value, dtype=float).ravel()
            if flat.size != self.widths[field]:
                raise ValueError(f"layout {self.name}: {field} has {flat.size} values, its width is "
                                 f"{self.widths[field]}")
            vector[self.slice(field)] = flat
        return vector

    def view(self, vector: np.ndarray) -> Mapping[str, float | np.ndarray]:
        """The fields of ``vector`` by name: a float for a field of width 1, an array view otherwise."""
        if vector.shape[-1] != self.size:
            raise ValueError(f"layout {self.name}: a vector of {vector.shape[-1]} slots, the layout has {self.size}")
        return {field: (float(vector[self.offsets[field]]) if width == 1 else vector[self.slice(field)])
                for field, width in self.widths.items()}
