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


#: The optional blocks each [positioning] kind of a mission file needs (no kind: fixes of the position, or none).
_BLOCKS_OF_KIND = {None: (), "lbl": ("ranging",), "usbl": ("usbl", "usbl_fixes")}


@pytest.mark.parametrize("name", ["default", "survey_lbl", "survey_usbl"])
def test_a_run_flies_the_loop_compiled_for_the_acoustic_positioning_its_mission_file_has(monkeypatch, name):
    """The loop a Simulation asks for (run_ticks_of), and what the CLI compiles before it (loop_blocks_of), hold
    the optional blocks the mission file's [positioning] kind needs, read from the file: none for the tour, the
    LBL ranging for survey_lbl, USBL and its fixes for survey_usbl. Planted bugs it catches: needed_blocks keeping
    every optional block (the tour's first run would compile LBL's and USBL's kernels again: the figure of the
    cold compile), or reading the count of the wrong sensor row (the LBL survey without its ranges; its golden
    log fails too); the Simulation flying run_ticks whatever its sensors."""
    import tomllib

    from maresim.flight.loop_inputs import loop_blocks_of
    from maresim.flight.simulation import Simulation
    from maresim.mission.loading import load_mission
    from maresim.missions import FOLDER

    path = FOLDER / f"{name}.toml"
    expected = _BLOCKS_OF_KIND[tomllib.loads(path.read_text()).get("positioning", {}).get("kind")]
    asked, compiled = [], C.run_ticks_of
    monkeypatch.setattr(C, "run_ticks_of", lambda optional=(): asked.append(tuple(optional)) or compiled(optional))
    loaded = load_mission(path)
    Simulation(loaded)
    assert asked == [expected]
    assert loop_blocks_of(loaded) == expected


def test_each_loop_calls_the_ticks_of_its_blocks_and_no_other():
    """The loop of a set of optional blocks calls every block without a sensor and the ones named, in the order
    of BLOCKS; the tour's (run_ticks) calls none of the optional blocks' ticks; a name that is not an optional
    block is refused, naming the optional blocks. Planted bugs it catches: loop_blocks keeping every block (the
    tour's loop with LBL's kernels in it); the names' order followed instead of BLOCKS's (two compiled loops, and
    two cache entries, for one set of blocks)."""
    everyone = [block.name for block in BLOCKS]
    for optional in ((), ("ranging",), ("usbl_fixes", "usbl"), C.OPTIONAL_BLOCKS):
        called = [name[:-len("_tick")] for name in _calls_in_loop(C.loop_source(optional)) if name.endswith("_tick")]
        kept = [name for name in everyone if name not in C.OPTIONAL_BLOCKS or name in optional]
        assert called == kept, optional
    assert set(C.OPTIONAL_BLOCKS) == {"ranging", "usbl", "usbl_fixes"}
    assert C.run_ticks_of(("usbl_fixes", "usbl")) is C.run_ticks_of(("usbl", "usbl_fixes"))
    with pytest.raises(ValueError, match=r"\['lbl'\] are not optional blocks of the loop \(ranging, usbl, usbl_fixes\)"):
        C.run_ticks_of(("lbl",))
