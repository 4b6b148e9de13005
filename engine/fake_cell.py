"""The scripted fake cell (the name :mod:`engine.ports` refers to); it lives in
:mod:`engine.fake`."""

from __future__ import annotations

from .fake import (
    FakeCell,
    FakeCellConfig,
    FakeFixedConfig,
    FakeHexapodConfig,
    FakePartConfig,
    FakeToolConfig,
    default_fake_cell,
    default_fake_cell_config,
)

__all__ = ["FakeCell", "FakeCellConfig", "FakeFixedConfig", "FakeHexapodConfig",
           "FakePartConfig", "FakeToolConfig", "default_fake_cell", "default_fake_cell_config"]
