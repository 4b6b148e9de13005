"""Plain-text tables of the command line (:mod:`console.commands.tables`): the key column is
never cut, the others wrap to fit the terminal, nothing is lost."""

from __future__ import annotations

import click

from console.commands.tables import column_widths, table_lines

COLUMNS = ["name", "kind", "version", "written", "by", "source"]


def _rows() -> list[list[str]]:
    return [["x07_bulb_holder_insert", "aldmp", "3", "2026-12-20 00:14:17", "root@vm", "teach"],
            ["x07_bulb_holder_remove", "aldmp", "1", "2026-12-20 00:15:02", "root@vm", "teach"],
            ["x07_bulb_holder_rotate_check", "cartesian_dmp", "12",
             "2026-12-20 00:16:44", "operator@cell-pc-2", "import"]]


def _cells(lines: list[str]) -> list[list[str]]:
    return [[c.strip() for c in line.split("│")] for line in lines[3:]]


def test_a_table_that_fits_is_one_line_per_row_with_every_cell_whole() -> None:
    rows = _rows()[:2]
    lines = [click.unstyle(line) for line in table_lines("2 skills", COLUMNS, rows, 120)]
    assert lines[0] == "2 skills"
    assert [c.strip() for c in lines[1].split("┃")] == COLUMNS
    assert set(lines[2]) == {"━", "╇"}
    assert _cells(lines) == rows
    assert len({len(line) for line in lines[1:3]}) == 1      # header and rule align


def test_at_80_columns_names_stay_whole_and_other_columns_wrap_without_loss() -> None:
    rows = _rows()
    lines = [click.unstyle(line) for line in table_lines("3 skills", COLUMNS, rows, 80)]
    assert max(len(line) for line in lines) <= 80
    names = [line.split("│")[0].strip() for line in lines[3:]]
    assert [n for n in names if n] == [r[0] for r in rows]   # whole, never "x07_bulb_hold…"
    # every cell's words appear, in order, in the lines of its row
    cells = _cells(lines)
    starts = [i for i, c in enumerate(cells) if c[0]] + [len(cells)]
    for row, a, b in zip(rows, starts, starts[1:], strict=False):
        for j, value in enumerate(row):
            joined = " ".join(c[j] for c in cells[a:b] if c[j])
            assert joined.replace(" ", "") == value.replace(" ", ""), (j, joined, value)


def test_widths_narrow_the_widest_wrappable_column_first_down_to_its_longest_word() -> None:
    columns = ["name", "note"]
    rows = [["a_long_skill_name", "restored from version 12 after a safe stop"]]
    widths = column_widths(columns, rows, 40)
    assert widths[0] == len("a_long_skill_name")
    assert sum(widths) + 3 == 40 and widths[1] >= len("restored")
