"""Many fits of one structure: in this process, or on Dask's distributed scheduler.

A batch is a list of tasks, each a picklable argument of one module-level function. In
this process (``workers=0``) the tasks run one after another and every fit after the first
reuses the compiled programs of the first (the campaigns' arrays are arguments, padded to
shared sizes). With ``workers=N`` an embedded :class:`distributed.LocalCluster` of N worker
processes runs them, each compiling once and keeping its executables across tasks (and the
compilation cache on disk serves the later workers); with ``scheduler="tcp://host:8786"``
the same batch runs on a user's cluster. A worker that dies loses only the task it was
running: the scheduler runs it again elsewhere, and the result says which tasks were rerun.
"""

import contextlib
import json
import logging
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError
from .io import atomic_path, check_writable, jsonable


@dataclass
class Batch:
    """The results of a batch, in the order of its tasks."""

    results: list
    retried: list = field(default_factory=list)  # {"task": i, "times": k} of rerun tasks
    workers: int = 0  # 0: this process
    wall_s: float = 0.0


def default_workers() -> int:
    """One worker per core the process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_batch(fn, tasks, *, workers=0, scheduler=None, progress=False, desc="fits") -> Batch:
    """Run ``fn(task)`` for every task; see the module's description.

    ``workers`` 0 runs in this process; ``None`` one worker per core; ``scheduler`` the
    address of a running Dask scheduler (its workers need crater_infer installed).
    """
    t0 = time.perf_counter()
    tasks = list(tasks)
    if scheduler is None and workers == 0:
        out = []
        with _bar(progress, len(tasks), desc) as bar:
            for task in tasks:
                out.append(fn(task))
                bar.update(1)
        return Batch(out, [], 0, time.perf_counter() - t0)
    from distributed import Client, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            n = default_workers() if workers is None else int(workers)
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        token = uuid.uuid4().hex[:8]
        keys = [f"crater-infer-{desc}-{token}-{i}" for i in range(len(tasks))]
        futures = [client.submit(fn, t, key=k, pure=False) for t, k in zip(tasks, keys)]
        with _bar(progress, len(tasks), desc) as bar:
            for _ in as_completed(futures):
                bar.update(1)
        results = client.gather(futures)  # raises the first task's error, if any
        reruns = client.run_on_scheduler(_suspicious, keys=keys)
        retried = [{"task": i, "times": reruns[k]} for i, k in enumerate(keys) if reruns.get(k)]
        return Batch(results, retried, n_workers, time.perf_counter() - t0)


def _suspicious(dask_scheduler, keys):
    """How many times each task was rerun because its worker died (on the scheduler)."""
    return {k: dask_scheduler.tasks[k].suspicious for k in keys if k in dask_scheduler.tasks}


@contextlib.contextmanager
def _bar(progress, total, desc):
    if not progress:
        yield _NoBar()
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit="fit")
    try:
        yield bar
    finally:
        bar.close()


class _NoBar:
    def update(self, n):
        pass


def _fit_task(task) -> dict:
    """A batch task: one campaign fitted (and its DataTree written) in a worker."""
    from ._config import enable_compilation_cache
    from .inference import fit

    enable_compilation_cache()
    campaign, model, kwargs, path = task
    t = time.perf_counter()
    f = fit(campaign, model, **kwargs)
    if path is not None:
        f.save(path)
    d = f.diagnostics
    return {
        "campaign": str(campaign),
        "impacts": int(f.attrs.get("campaign_n_impacts", 0)),
        "observables": list(f.spec.blocks),
        "parameters": {k: {"mean": v["mean"], "sd": v["sd"]} for k, v in f.parameters.items()},
        "ok": bool(d.get("ok", True)),
        "max_r_hat": d.get("max_r_hat"),
        "warnings": d.get("warnings", []),
        "seconds": time.perf_counter() - t,
        "file": None if path is None else Path(path).name,
    }


def _names(campaigns) -> list[str]:
    """A file name for each campaign's fit: its folder or file name, made unique."""
    out, seen = [], {}
    for c in campaigns:
        stem = Path(str(c)).stem or "campaign"
        seen[stem] = seen.get(stem, 0) + 1
        out.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return out


def common_widths(campaigns, blocks=None) -> dict:
    """The rows of each observation block (and of the impacts and E* configurations) of
    the largest campaign: padded to these, every campaign of a batch has the same shapes.

    Every campaign is read here, before any fit: a bad file stops the batch before it starts.
    """
    from .campaign import load_campaign
    from .models import blocks_of
    from .models.data import build_data

    widths = {}
    for c in campaigns:
        ds = load_campaign(c)
        found = tuple(b for b in blocks_of(ds) if blocks is None or b in blocks)
        counts = build_data(ds, found, pad=False)[3]
        for k, v in counts.items():
            widths[k] = max(widths.get(k, 0), v)
    return widths


def fit_many(
    campaigns,
    model="sh",
    *,
    out=None,
    force=False,
    workers=0,
    scheduler=None,
    progress=False,
    **fit_kwargs,
) -> dict:
    """Fit ``model`` to every campaign (paths), one compiled model per structure.

    Returns a summary: one row per campaign (its constants' means and sds, diagnostics,
    time), the workers used, the tasks rerun after a worker died, and the wall time. With
    ``out`` a folder, each fit's DataTree (``NAME.nc``) and ``summary.json`` are written
    there, atomically: all of them or nothing.
    """
    campaigns = [str(c) for c in campaigns]
    if not campaigns:
        raise InputError("give at least one campaign to fit")
    if out is not None:
        check_writable(out, force, directory=True)
    fit_kwargs.setdefault("widths", common_widths(campaigns, fit_kwargs.get("blocks")))
    names = _names(campaigns)
    with contextlib.ExitStack() as stack:
        tmp = None
        if out is not None:
            tmp = stack.enter_context(atomic_path(out, force=force, directory=True))
        tasks = [
            (c, model, fit_kwargs, None if tmp is None else str(Path(tmp) / f"{n}.nc"))
            for c, n in zip(campaigns, names)
        ]
        batch = run_batch(
            _fit_task, tasks, workers=workers, scheduler=scheduler, progress=progress, desc="fits"
        )
        summary = {
            "model": model,
            "campaigns": batch.results,
            "workers": batch.workers,
            "retried": batch.retried,
            "wall_s": batch.wall_s,
        }
        if tmp is not None:
            (Path(tmp) / "summary.json").write_text(json.dumps(jsonable(summary), indent=2))
    return summary


def _estimate(p) -> str:
    return "-" if p is None else f"{p['mean']:.4g} ± {p['sd']:.2g}"


def summary_table(summary: dict) -> str:
    """One line per campaign: its constants (mean ± sd), diagnostics and time."""
    rows = summary["campaigns"]
    names = list(dict.fromkeys(k for r in rows for k in r["parameters"]))
    w = max(12, *(len(Path(r["campaign"]).name) + 2 for r in rows))
    head = f"{'campaign':<{w}}{'impacts':>8}" + "".join(f"{n:>20}" for n in names)
    lines = [head + f"{'r_hat':>8}{'s':>7}  checks"]
    for r in rows:
        cells = "".join(f"{_estimate(r['parameters'].get(n)):>20}" for n in names)
        rhat = r["max_r_hat"]
        lines.append(
            f"{Path(r['campaign']).name:<{w}}{r['impacts']:>8}{cells}"
            f"{'-' if rhat is None else format(rhat, '.3f'):>8}{r['seconds']:>7.1f}  "
            + ("ok" if r["ok"] else "FAILED")
        )
    where = f"{summary['workers']} workers" if summary["workers"] else "this process"
    lines.append(f"{len(rows)} fits in {summary['wall_s']:.1f} s ({where})")
    if summary["retried"]:
        lines.append(f"rerun after a worker died: {[r['task'] for r in summary['retried']]}")
    return "\n".join(lines)
