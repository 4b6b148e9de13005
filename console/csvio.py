"""Demonstration and trajectory CSV files (the ``skills`` package does no I/O).

A demonstration recorded on a robot is a CSV file with a header and one sample per row:

* joints: ``t,q1,q2,...,qn`` — time [s] and joint positions [rad or m];
* poses: ``t,x,y,z,qw,qx,qy,qz`` — time [s], position [m] and unit quaternion (scalar first).

:func:`read_demonstration` parses one into the engine's
:class:`~engine.demonstration.Demonstration`; fitting it is :mod:`engine.operations.teach`.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from engine.demonstration import Demonstration, space_of_columns
from engine.errors import BadInput, excerpt
from engine.store import MAX_PAYLOAD_BYTES

FloatArray = NDArray[np.float64]


#: Largest CSV file read [bytes]: the store's limit of a demonstration (32 MiB); a larger
#: file is refused before it is read (``/dev/zero`` included: reading stops at the cap).
MAX_CSV_BYTES = MAX_PAYLOAD_BYTES


def read_text(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of a CSV file, at most :data:`MAX_CSV_BYTES` (refused as BadInput, with
    the limit, before parsing anything)."""
    source = str(path)
    limit = f"{MAX_CSV_BYTES / 2**20:.0f} MiB"
    try:
        p = Path(path)
        if p.stat().st_size > MAX_CSV_BYTES:
            raise BadInput(f"{source} is {p.stat().st_size / 2**20:.0f} MiB, more than the "
                           f"{limit} a {what} may have; record it at a lower rate or split it")
        with p.open("rb") as f:
            data = f.read(MAX_CSV_BYTES + 1)
    except FileNotFoundError:
        raise BadInput(f"{what} {source} does not exist") from None
    except IsADirectoryError:
        raise BadInput(f"{source} is a folder, not a {what}") from None
    except OSError as exc:
        raise BadInput(f"cannot read {source}: {exc.strerror}") from None
    if len(data) > MAX_CSV_BYTES:
        raise BadInput(f"{source} is more than the {limit} a {what} may have (it is not a "
                       "regular file, or grew while read)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BadInput(f"{source} is not UTF-8 text (byte {exc.start}); expected a CSV "
                       "file") from None


def read_demonstration(path: str | Path) -> Demonstration:
    """Read a demonstration CSV; :class:`BadInput` names the file and line of any problem."""
    source = str(path)
    text = read_text(path, "demonstration file")
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise BadInput(f"{source} is empty; expected a header t,q1..qn or t,x,y,z,qw,qx,qy,qz")
    header = [c.strip() for c in rows[0]]
    if not header or header[0] != "t":
        raise BadInput(f"{source}: the first column must be t (time in seconds), header is "
                       f"{','.join(header)}")
    columns = header[1:]
    space = space_of_columns(columns, source)
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise BadInput(f"{source}:{i}: expected {len(header)} values, got {len(row)}")
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise BadInput(f"{source}:{i}: column {header[j]} is {excerpt(cell)}, not a "
                               "number") from None
            if not math.isfinite(v):
                raise BadInput(f"{source}:{i}: column {header[j]} is {cell}; only finite "
                               "numbers are allowed")
            values[i - 2, j] = v
    if values.shape[0] < 2:
        raise BadInput(f"{source} has {values.shape[0]} samples; a demonstration needs at least 2")
    return Demonstration(values[:, 0].copy(), values[:, 1:].copy(), space, tuple(columns),
                         source)


def read_matrix(path: str | Path) -> FloatArray:
    """Numbers of a CSV file (an optional non-numeric header row is skipped), shape (n, m)."""
    source = str(path)
    text = read_text(path)
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    out: list[list[float]] = []
    for i, row in enumerate(rows, start=1):
        try:
            vals = [float(c) for c in row]
        except ValueError:
            if i == 1:
                continue
            raise BadInput(f"{source}:{i}: expected numbers, got {','.join(row)}") from None
        if not all(math.isfinite(v) for v in vals):
            raise BadInput(f"{source}:{i}: only finite numbers are allowed")
        if out and len(vals) != len(out[0]):
            raise BadInput(f"{source}:{i}: expected {len(out[0])} values, got {len(vals)}")
        out.append(vals)
    if not out:
        raise BadInput(f"{source} holds no rows of numbers")
    return np.asarray(out, dtype=np.float64)


def write_trajectory(out: TextIO, t: FloatArray, y: FloatArray, columns: list[str]) -> None:
    """Write ``t`` (K,) and ``y`` (K, d) as CSV with header ``t,<columns>`` (full precision)."""
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t", *columns])
    for tk, row in zip(t.tolist(), y.tolist(), strict=True):
        writer.writerow([repr(tk), *(repr(v) for v in row)])
