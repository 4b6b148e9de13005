"""Plain-text tables for the command line, drawn like rich's (heavy head, no outer edge).

``rich.table`` lays out and renders every cell through its generic machinery: 1,000 skills take
about 0.5 s of CPU to print, more than everything else ``cell skills ls`` does. A listing is
plain text in columns, so it is laid out here in one pass: the first column (the key, e.g. a
skill's name) is never cut or wrapped; when the table is wider than the terminal the other
columns wrap at word boundaries, the widest first (and break words only when that is not
enough). Nothing is truncated; a table is wider than the terminal only when its first column
and the other headers alone do not fit.
"""

from __future__ import annotations

import shutil
import textwrap
from collections.abc import Sequence

import click

#: Smallest width a wrapped column is given (characters).
MIN_WRAP_WIDTH = 6


def column_widths(columns: Sequence[str], rows: Sequence[Sequence[str]], width: int
                  ) -> list[int]:
    """Width of each column so that the table fits ``width`` characters where it can.

    Parameters
    ----------
    columns : sequence of str
        Headers.
    rows : sequence of sequence of str
        Cells, ``len(columns)`` per row.
    width : int
        Characters available per line (the separators take 3 each).

    Returns
    -------
    list of int
        The natural width (longest cell or header) of each column, with the widest columns
        after the first narrowed until the table fits or nothing can be narrowed further:
        first down to their longest word (the cells wrap at spaces), then down to their
        header or :data:`MIN_WRAP_WIDTH` (long words are broken).
    """
    widths = [max([len(c), *(len(r[i]) for r in rows)]) for i, c in enumerate(columns)]
    words = [max([len(c), *(len(w) for r in rows for w in r[i].split())])
             for i, c in enumerate(columns)]
    excess = sum(widths) + 3 * (len(widths) - 1) - width
    # First wrap at spaces (down to the longest word), then break words (down to the header).
    for floor in ([widths[0], *words[1:]],
                  [widths[0], *(min(w, max(len(c), MIN_WRAP_WIDTH))
                                for w, c in zip(words[1:], columns[1:], strict=True))]):
        while excess > 0:
            room = [(w - f, i) for i, (w, f) in enumerate(zip(widths, floor, strict=True))
                    if i > 0 and w > f]
            if not room:
                break
            _, i = max(room)
            widths[i] -= 1
            excess -= 1
    return widths


def table_lines(title: str, columns: Sequence[str], rows: Sequence[Sequence[str]],
                width: int) -> list[str]:
    """The lines of the table: title, header, rule, then each row (a wrapped cell continues
    on the lines below its row's first). Header and title are styled (bold, italic)."""
    widths = column_widths(columns, rows, width)
    last = len(widths) - 1

    def line(cells: Sequence[str], sep: str) -> str:
        return sep.join(c.ljust(w) if i < last else c for i, (c, w)
                        in enumerate(zip(cells, widths, strict=True))).rstrip()

    rule = "╇".join("━" * (w + (1 if i in (0, last) else 2)) for i, w in enumerate(widths))
    out = [click.style(title, italic=True),
           click.style(line(columns, " ┃ "), bold=True), rule]
    for row in rows:
        if all(len(c) <= w for c, w in zip(row, widths, strict=True)):
            out.append(line(row, " │ "))
            continue
        parts = [[c] if i == 0 or len(c) <= w else
                 textwrap.wrap(c, w, break_on_hyphens=False) or [""]
                 for i, (c, w) in enumerate(zip(row, widths, strict=True))]
        for k in range(max(len(p) for p in parts)):
            out.append(line([p[k] if k < len(p) else "" for p in parts], " │ "))
    return out


def print_table(title: str, columns: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """Print the table on stdout, as wide as the terminal (``$COLUMNS``, else 80)."""
    width = shutil.get_terminal_size((80, 24)).columns
    click.echo("\n".join(table_lines(title, columns, rows, width)))
