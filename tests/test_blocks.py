"""The closed loop as a list of blocks (maresim.sim.loop_blocks): the compiled loop follows the list, the
README's table shows it, every log column has one block that writes it, and a block that reads a name the loop
does not have is refused when maresim is imported."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from maresim.layout import Fields
from maresim.sim import closed_loop as C
from maresim.sim.block import Block, check_blocks
from maresim.sim.loop_blocks import BLOCKS
from maresim.sim.tables import Column

README = Path(__file__).resolve().parents[1] / "README.md"


def _readme_blocks() -> list[str]:
    """The block names of the README's table (the first word of each row of the text block after 'How a tick
    runs'), in the README's order."""
    text = README.read_text()
    table = text[text.index("How a tick runs"):].split("```text\n", 1)[1].split("```", 1)[0]
    return [line.split()[0] for line in table.splitlines() if line and not line.startswith(" ")]


def _calls_in_loop(source: str) -> list[str]:
    """The functions called directly in the body of run_ticks's while loop, in order."""
    function = ast.parse(source).body[0]
    loop = next(node for node in function.body if isinstance(node, ast.While))
    names = []
    for statement in loop.body:
        for node in ast.walk(statement):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                names.append(node.func.id)
    return names


def test_the_loop_runs_the_blocks_of_the_readme_in_its_order():
    """run_ticks's tick calls one kernel per block, in the order the README's table gives, and each is the
    block's own tick kernel. Planted bugs it catches: the generator writing the blocks in reverse, or skipping
    the blocks without a state; the plant's block moved before the controllers in loop_blocks.py."""
    readme = _readme_blocks()
    assert readme == [block.name for block in BLOCKS]
    called = [name for name in _calls_in_loop(C.RUN_TICKS_SOURCE) if name.endswith("_tick")]
    assert called == [f"{name}_tick" for name in readme]
    assert readme.index("controllers") < readme.index("thrusters") < readme.index("plant")
    assert readme.index("instruments") < readme.index("estimation") < readme.index("supervisor")


def test_every_log_column_is_written_by_one_declared_block():
    """Each field of the log's Column is among the columns of exactly one block. Planted bug it catches: the
    plant block's columns declared without CURRENT_X (a column nobody owns)."""
    owners = {field: [block.name for block in BLOCKS if field in block.columns] for field in Column}
    assert {field.name: names for field, names in owners.items() if len(names) != 1} == {}


def test_the_blocks_states_are_disjoint_slots_of_the_run_vector():
    """Each block's state starts where Run says and the states do not overlap each other or the shared signals.
    Planted bug it catches: state_offsets not advancing past a block (two blocks on the same slots)."""
    slots = np.zeros(C.RUN_SIZE, dtype=int)
    for field in C.Run:
        slots[field:field + field.width] += 1
    assert (slots == 1).all()
    for block in BLOCKS:
        if block.state is not None:
            assert C.BLOCK_OFFSETS[block.name] >= C.Run.SNAPSHOT + C.Run.SNAPSHOT.width
        

def test_a_block_reading_an_unknown_name_is_refused_with_the_names_it_may_read():
    """A tick kernel with a parameter that is neither a signal nor a block's state is refused, naming the block,
    the parameter and what it could read; two blocks of one name are refused. Planted bug it catches: the
    check of the parameters removed (the loop would compile a NameError)."""
    def tick(row, navv):
        pass

    with pytest.raises(ValueError, match=r"block 'typo': its tick kernel reads \['navv'\].*\bnav\b"):
        check_blocks((*BLOCKS, Block(name="typo", description="", tick=tick)), C.TICK_SIGNALS, C.START_SIGNALS)
    with pytest.raises(ValueError, match="used twice"):
        check_blocks((*BLOCKS, BLOCKS[0]), C.TICK_SIGNALS, C.START_SIGNALS)


def test_a_block_state_shares_no_field_name_with_another():
    """The run vector's fields are named by the blocks' fields: a second block declaring a field of the same
    name is refused by closed_loop (_run_fields). Checked here on the names themselves, and on the refusal.
    Planted bug it catches: the check of repeated names removed (Run would alias two fields)."""
    names = [member.name for block in BLOCKS if block.state is not None for member in block.state]
    assert len(names) == len(set(names))
    with pytest.raises(ValueError, match="more than one block"):
        class Twin(Fields):
            LEG = 1

        original = C.BLOCKS
        try:
            C.BLOCKS = (*BLOCKS, Block(name="twin", description="", tick=BLOCKS[0].tick, state=Twin))
            C._run_fields()
        finally:
            C.BLOCKS = original


def test_the_generated_loop_views_each_block_state_where_the_run_layout_puts_it():
    """Each block's state view in the generated source starts at the offset of its first field in Run (the run
    vector's own layout, computed by Fields from the widths) and spans the block's fields. Planted bug it
    catches: state_offsets counting the blocks from the start of Shared instead of after it."""
    views = dict((name, (int(start), int(width))) for name, start, width in
                 re.findall(r"^    (\w+) = view\(run, (\d+), (\d+)\)$", C.RUN_TICKS_SOURCE, flags=re.M))
    for block in BLOCKS:
        if block.state is not None:
            members = list(block.state)
            assert views[block.name] == (C.Run[members[0].name], sum(member.width for member in members))
