"""Work on both cores from one process: threads for calls that release the GIL.

XLA's CPU device runs compiled programs called from two threads at once (dispatched from
one thread, they run one after another), and NumPy's large array operations release the
GIL too. Two kinds of work use that:

- :func:`side_by_side`: a few calls made at once and waited for (NUTS's two halves of
  the chains, chunk by chunk);
- :func:`in_order`: a function over many items, two at a time, its results in the
  items' order (a long plan's chunks of impacts).

Each has its own two threads, made on first use and kept for the process; neither may be
called from inside the other's work.
"""

import collections
import concurrent.futures
import functools
import os

_END = object()


CORES = "CRATER_INFER_CORES"
"""The environment variable that bounds the cores a process's threads use: 1 where
several processes share the cores already (a test session's workers, say)."""


def cores() -> int:
    """The cores this process may use: ``$CRATER_INFER_CORES`` where set, else its
    affinity's."""
    given = os.environ.get(CORES, "").strip()
    if given.isdigit() and int(given) >= 1:
        return int(given)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@functools.cache
def _threads(name):
    return concurrent.futures.ThreadPoolExecutor(2, thread_name_prefix=f"crater-{name}")


def _wait(call):
    import jax

    return jax.block_until_ready(call())


def side_by_side(calls) -> list:
    """The results of the calls, each of a compiled program: one call as it is, several
    from threads of their own (so that they run at once) and waited for."""
    if len(calls) == 1:
        return [calls[0]()]
    futures = [_threads("chains").submit(_wait, c) for c in calls]
    return [f.result() for f in futures]


def in_order(fn, items):
    """``fn(item)`` for each item, yielded in the items' order: the first alone (it
    compiles what the others reuse), then two at a time where there are two cores. At
    most two results wait beyond the one being yielded; an error, or the caller's leaving
    early, cancels what has not started."""
    items = list(items)
    if not items:
        return
    yield fn(items[0])
    if cores() < 2:
        for item in items[1:]:
            yield fn(item)
        return
    rest = iter(items[1:])
    pending: collections.deque = collections.deque()
    try:
        for item in rest:
            pending.append(_threads("chunks").submit(fn, item))
            if len(pending) == 2:
                break
        while pending:
            done = pending.popleft()
            following = next(rest, _END)  # started before waiting: two stay at work
            if following is not _END:
                pending.append(_threads("chunks").submit(fn, following))
            yield done.result()
    finally:
        for f in pending:
            f.cancel()
