"""The one timing harness of the benchmarks: a command in a fresh process, cold or warm.

Cold is what a newcomer meets: a HOME of its own that starts empty (no compiled programs, no
exports, no matplotlib or pint caches), or an empty compiled-program cache alone; warm is the
same command again with that HOME (or cache) kept. Wall times include Python's imports.

    with fresh_cache() as cache:
        cold = timed(cli("fit", campaign, "--model", "sh", "--json"), cache=cache)
        warm = timed(cli("fit", campaign, "--model", "sh", "--json"), cache=cache)
    cold.wall_s, cold.json()["runtime_s"]
    timed(cmd, home=home)  # with a HOME of its own (one that started empty: cold)
"""

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ACCEPTED = (0, 3)  # a fit that failed its checks still ran (and is timed)


@dataclass(frozen=True)
class Run:
    """A timed command: its wall time (with Python's imports) and what it printed."""

    wall_s: float
    stdout: str
    stderr: str
    returncode: int

    def json(self):
        """The command's ``--json`` output (its last JSON line where it printed more)."""
        try:
            return json.loads(self.stdout)
        except json.JSONDecodeError:
            return json.loads(self.stdout.strip().splitlines()[-1])


def cli(*args, python=sys.executable) -> list[str]:
    """``crater-infer ARGS`` run by ``python`` (the package of that interpreter)."""
    return [str(python), "-m", "crater_infer.cli", *map(str, args)]


def environment(home=None, cache=None) -> dict:
    """This process's environment for a timed command: with ``home``, a HOME of its own
    (its caches inside it, no CRATER_INFER_ or XDG_ settings of this one); with ``cache``,
    the compiled-program cache it uses (``off`` for none)."""
    env = dict(os.environ)
    if home is not None:
        env = {k: v for k, v in env.items() if not k.startswith(("CRATER_INFER", "XDG_"))}
        env.update(HOME=str(home), MPLCONFIGDIR=str(Path(home) / ".config" / "matplotlib"))
    if cache is not None:
        env["CRATER_INFER_JAX_CACHE"] = str(cache)
    return env


def timed(cmd, *, home=None, cache=None, cwd=ROOT, env=None, accept=ACCEPTED) -> Run:
    """Run ``cmd`` in a fresh process (see :func:`environment`) and time it; a status
    outside ``accept`` raises, with the end of its standard error."""
    env = environment(home, cache) if env is None else env
    t = time.perf_counter()
    done = subprocess.run(list(map(str, cmd)), cwd=cwd, env=env, capture_output=True, text=True)
    run = Run(time.perf_counter() - t, done.stdout, done.stderr, done.returncode)
    if accept and run.returncode not in accept:
        raise RuntimeError(f"{cmd} failed ({run.returncode}): {run.stderr[-3000:]}")
    return run


@contextlib.contextmanager
def fresh_cache():
    """An empty compiled-program cache folder, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        yield str(Path(tmp) / "cache")


def commit(where=ROOT) -> str:
    """The short commit of the checkout measured."""
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=where, capture_output=True, text=True
        )
    except OSError:
        return "unknown"
    return done.stdout.strip() or "unknown"
