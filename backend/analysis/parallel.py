"""Independent parts of one analysis side by side, on a second core.

The C kernels (:mod:`backend.analysis.native`) are called through ctypes,
which releases the GIL for the length of every foreign call (Python
documentation, ``ctypes``: "the Python global interpreter lock is released
before calling any function exported by these libraries"). A part that spends
its time in them, such as the reachability search or the strongly connected
components, therefore runs in parallel with whatever the calling thread does,
Python code included, as a fork-join pair: start the part, do the other
work, wait for the part.

A part gets a thread of its own only when the caller says the work is large
enough for that to pay (a tiny net starts no thread) and a second core is
free (:func:`threads_allowed`). ``RTM_THREADS=1`` runs every part in the
calling thread instead, at the point where it is started, and
``RTM_THREADS=2`` gives it a thread whatever the load; tests compare the two. The results never
depend on the choice: the parts share no mutable state, and each is computed
exactly as it would be alone.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["Aside", "threads_allowed"]

T = TypeVar("T")


def threads_allowed() -> bool:
    """Whether a part may get a thread of its own.

    Not with ``RTM_THREADS=1``, nor on one core (those this process may run
    on: a container or taskset may allow fewer than the machine has). With
    ``RTM_THREADS`` set to more, yes. Unset, only while the machine has a
    core to spare, by its one-minute load average as ``make -l`` judges it:
    two memory-bound kernels made to share one core evict each other's cache
    lines and were measured slower together than one after the other
    (BENCHMARKS.md, "the whole process and the second core").
    """
    setting = os.environ.get("RTM_THREADS", "").strip()
    if setting == "1":
        return False
    if hasattr(os, "sched_getaffinity"):
        cores = len(os.sched_getaffinity(0))
    else:
        cores = os.cpu_count() or 1
    if cores < 2:
        return False
    if setting:
        return True
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average on this system
        return True
    return load < cores - 0.5


class Aside(Generic[T]):
    """``fn()`` in a thread of its own when ``worth_a_thread`` (and
    :func:`threads_allowed`), else run at once in the calling thread (an
    error then raised at once, as a plain call would); :meth:`result` waits
    for it and returns its value or raises the thread's error.

    The thread is a daemon: an interrupted command does not wait for a part
    whose result nobody will read.
    """

    def __init__(self, fn: Callable[[], T], worth_a_thread: bool) -> None:
        self._value: T | None = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if worth_a_thread and threads_allowed():
            self._thread = threading.Thread(target=self._run, args=(fn,), daemon=True)
            self._thread.start()
        else:
            self._value = fn()

    @property
    def threaded(self) -> bool:
        """Whether the part ran in a thread of its own."""
        return self._thread is not None

    def _run(self, fn: Callable[[], T]) -> None:
        try:
            self._value = fn()
        except BaseException as err:  # handed to the caller by result()
            self._error = err

    def result(self) -> T:
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]
