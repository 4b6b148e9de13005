"""Scripted fake cell: a deterministic test double of every device port (see
:mod:`engine.fake.cell`)."""

from __future__ import annotations

from .cell import FakeCell, default_fake_cell
from .config import (
    FakeCellConfig,
    FakeFixedConfig,
    FakeHexapodConfig,
    FakePartConfig,
    FakeToolConfig,
    default_fake_cell_config,
)

__all__ = ["FakeCell", "FakeCellConfig", "FakeFixedConfig", "FakeHexapodConfig",
           "FakePartConfig", "FakeToolConfig", "default_fake_cell", "default_fake_cell_config"]
