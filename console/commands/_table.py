"""Plain-text tables of the ``ls``-like commands, sized for the terminal (80 columns over SSH).

The leading *key* columns (a skill's name, a run's or a job's id: what the operator types back)
are never cut, folded or wrapped. The other columns share the rest of the line and wrap between
words (a word is folded only when even its own width does not fit). A name too long to leave
the other columns room is printed whole on a line of its own, its row on the lines below.
"""

from __future__ import annotations

import shutil
import textwrap
from collections.abc import Sequence

#: Spaces between columns.
GAP = 2
#: Columns the non-key columns keep at least, each (when the terminal has them).
MIN_COLUMN = 4
#: Room of a non-key column before the first key column gives up its width: longer words in
#: it fold rather than push a name onto a line of its own.
WORD_ROOM = 10


def _wrap(text: str, width: int) -> list[str]:
    return textwrap.wrap(text, width, break_long_words=True, break_on_hyphens=False) or [""]


def _longest_word(texts: Sequence[str]) -> int:
    return max([len(w) for t in texts for w in t.split()] or [1])


def table_lines(columns: Sequence[str], rows: Sequence[Sequence[str]], *, keys: int = 1,
                width: int = 80) -> list[str]:
    """The table as lines of at most ``width`` characters (a key longer than the line is the
    one exception: it is printed whole).

    Parameters
    ----------
    columns : sequence of str
        Column headers.
    rows : sequence of sequence of str
        One row per entry, one text per column.
    keys : int
        Leading columns kept whole.
    width : int
        Characters per line.

    Returns
    -------
    list of str
        Header lines, a rule, then the rows.
    """
    n = len(columns)
    cells = [[str(c) for c in r] for r in rows]
    natural = [max([len(columns[j]), *(len(r[j]) for r in cells)]) for j in range(n)]
    floor = [min(natural[j], max(MIN_COLUMN, len(columns[j].split()[0]) if columns[j] else 1))
             for j in range(n)]
    words = [min(natural[j], _longest_word([columns[j], *(r[j] for r in cells)]))
             for j in range(n)]
    widths = natural[:]
    # the first key gives up room when the other columns would fold words shorter than
    # WORD_ROOM: it keeps the width of its longest entry that fits, longer ones go on a line
    # of their own
    need = sum(min(w, WORD_ROOM) for w in words[keys:]) + sum(widths[1:keys]) + GAP * (n - 1)
    if keys and widths[0] + need > width:
        fits = [len(r[0]) for r in cells if len(r[0]) <= width - need]
        widths[0] = max([len(columns[0]), *fits])
    # the other columns: shrink the widest until the line fits, first down to its longest
    # word (wrapping between words), then down to its floor (folding words)
    room = width - sum(widths[:keys]) - GAP * (n - 1)
    for limit in (words, floor):
        while sum(widths[keys:]) > room:
            j = max(range(keys, n), key=lambda k: widths[k] - limit[k])
            if widths[j] <= limit[j]:
                break
            widths[j] -= 1

    def block(texts: Sequence[str]) -> list[str]:
        parts = [[t] if j < keys else _wrap(t, widths[j]) for j, t in enumerate(texts)]
        height = max(len(p) for p in parts)
        out = []
        for i in range(height):
            line = (" " * GAP).join((p[i] if i < len(p) else "").ljust(widths[j])
                                    for j, p in enumerate(parts))
            out.append(line.rstrip())
        return out

    lines = block(columns)
    lines.append("─" * min(width, sum(widths) + GAP * (n - 1)))
    for r in cells:
        if keys and len(r[0]) > widths[0]:
            lines.append(r[0])                       # whole, on a line of its own
            r = ["", *r[1:]]
        lines.extend(block(r))
    return lines


def terminal_width() -> int:
    """Columns of the terminal (``$COLUMNS`` first; 80 when unknown)."""
    return shutil.get_terminal_size((80, 24)).columns


__all__ = ["table_lines", "terminal_width"]
