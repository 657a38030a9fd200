"""The compiled backend's worker threads, kept from batch to batch.

A search runs hundreds of small batches (a ``topp`` plan about a hundred of one or two
runs); starting two threads for each costs more than a short run on a loaded machine
(0.2 ms idle, 2.7 ms at load 9, per batch), so :class:`ThreadPool` keeps them.
"""

from __future__ import annotations

import os
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor

PREFIX = "planner-kernel"  # the names of the kept threads


class ThreadPool:
    """A pool of worker threads owned by ``owner`` (shut down when it is collected)."""

    def __init__(self, owner: object) -> None:
        self._owner = weakref.ref(owner)
        self._pool: tuple[int, int, ThreadPoolExecutor] | None = None  # (pid, size, pool)

    def get(self, n: int) -> ThreadPoolExecutor | None:
        """The pool of ``n`` threads, or None inside one of its threads (a batch started
        there runs on a pool of its own, so that it cannot wait for itself)."""
        if threading.current_thread().name.startswith(PREFIX):
            return None
        pid = os.getpid()  # a forked process has the object but not its threads
        if self._pool is None or self._pool[:2] != (pid, n):
            if self._pool is not None and self._pool[0] == pid:
                self._pool[2].shutdown(wait=False)
            pool = ThreadPoolExecutor(n, thread_name_prefix=PREFIX)
            owner = self._owner()
            if owner is not None:
                weakref.finalize(owner, pool.shutdown, wait=False)
            self._pool = (pid, n, pool)
        return self._pool[2]

    def map(self, work, n: int) -> None:
        """``work(i)`` for i < ``n`` on ``n`` threads, until every call returns."""
        pool = self.get(n)
        if pool is None:
            with ThreadPoolExecutor(n) as fresh:
                list(fresh.map(work, range(n)))
        else:
            list(pool.map(work, range(n)))
