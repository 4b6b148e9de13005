"""The console's watch on the store when no cell server pushes its changes.

The cell server publishes the store's change stamp (:class:`engine.remote.push.StoreUpdate`);
a console without a server (the fake cell, store-only screens) or whose subscription broke
watches the stamp itself: :meth:`engine.store.Database.change_stamp` is one read of a few bytes
(a counter that every committing write in any process advances), never a re-read of the
store, so a 50 ms period costs nothing and a change made elsewhere shows within it.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

#: Seconds between two looks at the stamp.
PERIOD = 0.05


class StoreWatch:
    """Calls ``on_change(stamp)`` from a thread of its own whenever ``stamp()`` changes, while
    ``pushed()`` is False (someone else delivers the changes then; the watch does not read).

    Parameters
    ----------
    stamp : callable
        ``stamp()`` -> a cheap change stamp of the store.
    on_change : callable
        ``on_change(stamp)`` from the watch's thread.
    pushed : callable, optional
        True while the changes arrive by push.
    period : float
        [s] between two looks.
    """

    def __init__(self, stamp: Callable[[], Any], on_change: Callable[[Any], None], *,
                 pushed: Callable[[], bool] = lambda: False, period: float = PERIOD) -> None:
        self._stamp = stamp
        self._on_change = on_change
        self._pushed = pushed
        self.period = float(period)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.last: Any = None

    def start(self) -> None:
        """Start watching (idempotent); the first stamp is taken as the current one."""
        if self._thread is None:
            self.last = self._read()
            self._thread = threading.Thread(target=self._run, name="store-watch", daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 1.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def _read(self) -> Any:
        try:
            return self._stamp()
        except OSError as exc:     # a store being moved or a full disk: try again next time
            log.warning("reading the store's change stamp failed: %s", exc)
            return self.last

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            if self._pushed():
                continue
            stamp = self._read()
            if stamp == self.last:
                continue
            self.last = stamp
            try:
                self._on_change(stamp)
            except Exception:
                log.exception("a store watcher's callback failed")


class Coalesce:
    """At most one re-read of a view at a time: :meth:`request` starts ``start()`` now, or once
    more after the running one reported :meth:`done` (changes that come while a re-read runs
    cost one more re-read, not one each). UI thread only."""

    def __init__(self, start: Callable[[], object]) -> None:
        self._start = start
        self.running = False
        self._again = False

    def request(self) -> None:
        if self.running:
            self._again = True
            return
        self.running = True
        self._start()

    def done(self) -> None:
        self.running = False
        if self._again:
            self._again = False
            self.request()
