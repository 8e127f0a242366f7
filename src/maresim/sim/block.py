"""What maresim knows of one block of the closed loop, and the loop written out from the list of blocks.

A :class:`Block` is one step of a control tick (the environment, an instrument, the estimator, the
supervisor, the leg sequence, the controllers, the thrusters, the plant), declared in its own module the
way a guidance mode is: its state (a :class:`~maresim.layout.Fields` class: its slots in the run vector,
which the loop passes to its kernels as a view named after the block), its kernels, the log columns it
writes and whether it can end the run. The loop's order of blocks is :mod:`maresim.sim.loop_blocks`.

A kernel's inputs and outputs are its parameters, by name: the loop's signals (:data:`SIGNALS`, the
vectors of the run's inputs and the views of the run vector every block may read or write: ``nav``,
``commands``, ``row`` ...) and the states of blocks (by their names), so nothing is declared twice. A
``tick`` kernel that can end the run (``ends_run``) returns RUN_GOING to go on, or the run's status,
having written the loop's STOP_TIME (and BAD_INDEX); the loop then logs no further block of that tick.

:func:`loop_source` writes the compiled loop's source from the blocks: a view per block state, then each
tick the blocks' ``tick`` kernels in order (all inlined, so the machine code is that of one function).
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from ..layout import Fields


class Loop(Fields):
    """The loop's own slots, first in the run vector: where the run is and how it ended."""

    TICK = 1  # the next tick to fly
    STATUS = 1  # RUN_GOING, then COMPLETED, TIME_LIMIT, ABORTED or an integrator code
    ROWS = 1  # log rows written (since the run's start)
    LOG_BASE = 1  # the tick of the log buffer's first row (0, or the first tick of a streamed chunk)
    BAD_INDEX = 1  # the state index an integrator failure names (-1 otherwise)
    STOP_TIME = 1  # when the run ended (s)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Block:
    """One block of the control tick: its name (also its state view's, in its kernels' parameters), a line
    for the docs, its ``tick`` kernel (called once a tick, in the loop's order), an optional ``start`` kernel
    (called by start_run, in the same order), its ``state`` (None: it keeps nothing between ticks), the log
    columns it writes (maresim.sim.tables.Column members), whether its tick can end the run, and the ``sensor``
    (its row of the sensor table, maresim.sensing.registry) whose samples it works on, if any: its tick does
    nothing in a run whose table holds none of them, and the loop compiled for such a run leaves it out (None: a
    block of every run's loop)."""

    name: str
    description: str
    tick: Any
    start: Any = None
    state: type[Fields] | None = None
    columns: tuple = ()
    ends_run: bool = False
    sensor: int | None = None

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"block {self.name!r}: its name is its state's view in the kernels: a lower-case "
                             f"identifier")


def parameters(function) -> tuple[str, ...]:
    """The parameter names of a kernel (the Python function of a numba dispatcher)."""
    return tuple(inspect.signature(getattr(function, "py_func", function)).parameters)


def check_blocks(blocks: tuple[Block, ...], signals: tuple[str, ...], start_signals: tuple[str, ...]) -> None:
    """Refuse a block list whose names repeat, or whose kernels read a name that is neither a signal nor a
    block's state (the ``tick`` kernels from ``signals``, the ``start`` kernels from ``start_signals``)."""
    names = [block.name for block in blocks]
    if len(set(names)) != len(names):
        raise ValueError(f"a block name is used twice: {names}")
    states = {block.name for block in blocks if block.state is not None}
    for block in blocks:
        for kind, function, known in (("tick", block.tick, signals), ("start", block.start, start_signals)):
            if function is None:
                continue
            unknown = [name for name in parameters(function) if name not in known and name not in states]
            if unknown:
                raise ValueError(f"block {block.name!r}: its {kind} kernel reads {unknown}, which are neither "
                                 f"signals of the loop ({', '.join(known)}) nor block states ({', '.join(states)})")


def _call(function_name: str, function) -> str:
    return f"{function_name}({', '.join(parameters(function))})"


def block_views(blocks: tuple[Block, ...], offsets: dict[str, int], indent: str) -> list[str]:
    """Lines that bind each block's state view (``name = view(run, offset, width)``)."""
    return [f"{indent}{block.name} = view(run, {offsets[block.name]}, {_width(block.state)})"
            for block in blocks if block.state is not None]


def _width(fields: type[Fields]) -> int:
    return sum(member.width for member in fields)


def tick_lines(blocks: tuple[Block, ...], indent: str) -> tuple[list[str], dict[str, Any]]:
    """The body of one tick: each block's tick kernel called with its parameters; a block that can end the run
    breaks out of the loop with its status. Returned with the namespace the lines call into."""
    lines, namespace = [], {}
    for block in blocks:
        name = f"{block.name}_tick"
        namespace[name] = block.tick
        if block.ends_run:
            lines += [f"{indent}end = {_call(name, block.tick)}",
                      f"{indent}if end != RUN_GOING:",
                      f"{indent}    status = end",
                      f"{indent}    break"]
        else:
            lines.append(f"{indent}{_call(name, block.tick)}")
    return lines, namespace


def start_lines(blocks: tuple[Block, ...], indent: str) -> tuple[list[str], dict[str, Any]]:
    """Each block's start kernel called with its parameters, in the blocks' order."""
    lines, namespace = [], {}
    for block in blocks:
        if block.start is not None:
            name = f"{block.name}_start"
            namespace[name] = block.start
            lines.append(f"{indent}{_call(name, block.start)}")
    return lines, namespace


def state_offsets(blocks: tuple[Block, ...], first: int) -> tuple[dict[str, int], int]:
    """Where each block's state starts in the run vector, laid out from ``first`` in the blocks' order; and
    where the last one ends."""
    offsets, at = {}, first
    for block in blocks:
        if block.state is not None:
            offsets[block.name] = at
            at += _width(block.state)
    return offsets, at
