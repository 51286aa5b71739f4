"""XLA's compilations inside a block: how many and how many CPU seconds (the one listener
of the package, its tests and benchmarks)."""

import contextlib
from dataclasses import dataclass

import jax

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


@dataclass
class Compiles:
    """What XLA compiled while the block ran (filled as it runs)."""

    count: int = 0
    seconds: float = 0.0  # CPU seconds, summed over the threads that compile side by side


@contextlib.contextmanager
def compiles():
    """Count XLA's compilations inside the block, and the seconds they took.

    Only XLA's own compilation is counted: those events follow one another, where the
    tracing events of nested functions nest and would count twice. The listener is
    registered for the block only: importing the package registers none.
    """
    found = Compiles()

    def listen(event: str, duration_secs: float, **kwargs: str | int) -> None:
        if event == COMPILE_EVENT:
            found.count += 1
            found.seconds += duration_secs

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield found
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
