"""Optional capabilities of a cell, beyond the production ports of :mod:`engine.ports`.

A real cell offers the ports and nothing else. A simulation or a test double can do more: draw
itself, take injected faults, save and restore its mechanical state, read every device in one
go. Each such capability is its own small Protocol, discovered with ``isinstance`` (never with
``hasattr``/``getattr`` on a name): code that needs one asks

>>> if isinstance(cell, Renderer):                                  # doctest: +SKIP
...     cell.snapshot(path, width=160, height=120)

The cell server (:mod:`engine.remote`) tells its clients which capabilities the served cell
has, and the client offers exactly those, so ``isinstance`` gives the same answer through the
wire as it does in the server's process (:data:`engine.remote.CARRIED` lists the ones the wire
carries; ``Closeable`` and ``CellReader`` a client has of its own: it closes its connections and
reads the whole cell in one request).

Every Protocol here is ``runtime_checkable``: ``isinstance`` checks that the members exist, not
their signatures; mypy checks the signatures.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from .ports import FaultKind

if TYPE_CHECKING:
    from .reading import CellReading


@runtime_checkable
class FaultInjector(Protocol):
    """A cell that can be told to fail (tests and operator training; never a real cell)."""

    def inject_fault(self, kind: FaultKind, device: str = "", *, count: int = 1) -> None:
        """Make the next ``count`` matching actions of ``device`` ("" any) fail with ``kind``."""
        ...


@runtime_checkable
class Renderer(Protocol):
    """A cell that can draw a picture of itself."""

    def snapshot(self, path: str | Path, width: int = 320,
                 height: int = 240) -> dict[str, float]:
        """Render to the PNG file ``path``; returns timings [ms] and the size (``bytes``)."""
        ...


@runtime_checkable
class Persistable(Protocol):
    """A cell whose mechanical state (rail, table, plates, arm, latch, tools) can be saved as
    plain JSON and put back into a freshly built cell of the same configuration."""

    def sim_state(self) -> dict[str, Any]:
        """The state as plain JSON types."""
        ...

    def restore(self, state: dict[str, Any]) -> None:
        """Put this (fresh) cell into ``state``; raises :class:`~engine.errors.BadInput` when
        it is malformed."""
        ...


@runtime_checkable
class Closeable(Protocol):
    """A cell that holds resources (a physics client, an owner lock, a connection)."""

    def close(self) -> None:
        """Release them; the cell is unusable afterwards."""
        ...


@runtime_checkable
class CellReader(Protocol):
    """A cell that reads every device state in one go (a served cell: in one request)."""

    def read(self) -> CellReading:
        """The states of every device at one instant (see :func:`engine.reading.read_cell`)."""
        ...
