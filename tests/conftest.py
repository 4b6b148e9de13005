"""Suite-wide safety net: no child process outlives the test session.

A process pool broken mid-test (a worker killed on purpose, `tests/engine/test_parallel_*`)
can, through a race inside CPython's ``ProcessPoolExecutor`` (its manager thread fails with
"dictionary changed size during iteration" while terminating the broken pool), leave a worker
alive that nobody stops; ``multiprocessing`` then waits for it at interpreter exit and the run
never ends after printing its summary. Terminate such leftovers when the session finishes.
"""

from __future__ import annotations

import multiprocessing

import pytest


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    for child in multiprocessing.active_children():
        child.terminate()
        child.join(timeout=5.0)
        if child.is_alive():
            child.kill()
