"""Temporary alias of :mod:`console.composition.cells` for :mod:`console.commands.behaviours`
(owned by another part of issue 12, which imports it from here); delete it when that import
names ``console.composition.cells``."""

from .composition.cells import CELL_KINDS, CellKind, close_cell, keep_cell, make_cell

__all__ = ["CELL_KINDS", "CellKind", "close_cell", "keep_cell", "make_cell"]
