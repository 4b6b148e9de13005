"""The ``cell`` fixture: one fresh cell per test, over every implementation of the ports.

"fake" is :func:`engine.fake.default_fake_cell`; "sim" is ``sim.cell.make_sim_cell(config=None,
seed=0)`` and is skipped (with the reason) while that factory does not exist.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from typing import Any

import pytest

from engine.fake import default_fake_cell

IMPLEMENTATIONS = ("fake", "sim")


def make_cell(implementation: str) -> Any:
    """A fresh default cell of ``implementation`` (skips when the sim is not there yet)."""
    if implementation == "fake":
        return default_fake_cell()
    try:
        module = importlib.import_module("sim.cell")
    except ModuleNotFoundError as err:
        if err.name not in ("sim.cell", "sim"):
            raise
        pytest.skip(f"sim.cell does not exist yet ({err})")
    factory = getattr(module, "make_sim_cell", None)
    if factory is None:
        pytest.skip("sim.cell has no make_sim_cell(config=None, seed=0) yet")
    return factory(config=None, seed=0)


@pytest.fixture(params=IMPLEMENTATIONS)
def cell(request: pytest.FixtureRequest) -> Iterator[Any]:
    c = make_cell(request.param)
    yield c
    close = getattr(c, "close", None)
    if callable(close):
        close()
