"""Work on both cores (crater_infer.base.parallel): results in order, errors said."""

import threading
import time

import pytest

from crater_infer.base import parallel


def test_in_order_yields_every_result_in_the_items_order(monkeypatch):
    monkeypatch.setattr(parallel, "cores", lambda: 2)
    seen = []

    def slow_first(i):
        seen.append((i, threading.current_thread().name))
        time.sleep(0.02 if i % 2 else 0.0)  # odd items finish after the next even one
        return i * i

    assert list(parallel.in_order(slow_first, range(9))) == [i * i for i in range(9)]
    assert seen[0] == (0, threading.main_thread().name)  # the first alone, here
    assert {name for i, name in seen[1:]} <= {
        f"crater-chunks_{k}" for k in range(2)
    }  # the rest in the two threads


@pytest.mark.parametrize("n_cores", [1, 2])
def test_in_order_raises_the_first_error_and_starts_nothing_more(monkeypatch, n_cores):
    monkeypatch.setattr(parallel, "cores", lambda: n_cores)
    started = []

    def fail_at_three(i):
        started.append(i)
        if i == 3:
            raise ValueError("three")
        time.sleep(0.01)
        return i

    got = []
    with pytest.raises(ValueError, match="three"):
        for r in parallel.in_order(fail_at_three, range(50)):
            got.append(r)
    assert got == [0, 1, 2]
    time.sleep(0.05)  # what had started has ended
    assert max(started) <= 5  # at most two started beyond the one that failed


def test_side_by_side_returns_each_calls_result():
    import jax.numpy as jnp

    calls = [lambda k=k: jnp.arange(3) * k for k in range(2)]
    assert [r.tolist() for r in parallel.side_by_side(calls)] == [[0, 0, 0], [0, 1, 2]]
    assert parallel.side_by_side([lambda: 7]) == [7]


def test_the_cores_a_process_uses_can_be_bounded(monkeypatch):
    monkeypatch.setenv("CRATER_INFER_CORES", "1")
    assert parallel.cores() == 1
    monkeypatch.setenv("CRATER_INFER_CORES", "not a number")  # ignored
    assert parallel.cores() >= 1
    monkeypatch.delenv("CRATER_INFER_CORES")
    assert parallel.cores() == len(__import__("os").sched_getaffinity(0))
