"""Work split over threads (private): numpy releases the GIL in its loops."""

from __future__ import annotations

import os
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import Callable, Iterable, TypeVar

T = TypeVar("T")
R = TypeVar("R")


def default_workers() -> int:
    """Worker threads by default: the usable cores, at most 4."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:   # not on Linux
        n = os.cpu_count() or 1
    return max(1, min(4, n))


def thread_map(fn: Callable[[T], R], items: Iterable[T], workers: int, *,
               on_error: Callable[[], object] | None = None) -> list[R]:
    """``[fn(x) for x in items]``, in order, on up to ``workers`` threads.

    The first error of any item (or Ctrl-C in the caller) is raised as soon as it
    happens, not after the items before it: the items not started are cancelled,
    ``on_error()`` is called (e.g. to ask the running ones to stop early), and the error
    is raised once the running ones end.
    """
    items = list(items)
    if workers <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(max_workers=min(workers, len(items))) as pool:
        futures = [pool.submit(fn, x) for x in items]
        try:
            wait(futures, return_when=FIRST_EXCEPTION)
            for f in futures:
                if f.done() and f.exception() is not None:
                    raise f.exception()
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            if on_error is not None:
                on_error()
            raise
