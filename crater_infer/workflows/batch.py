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
import importlib
import json
import logging
import os
import re
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .. import physics as ph
from ..base.atomic import atomic_path, check_writable, jsonable
from ..base.progress import progress_bar
from ..errors import InputError, Interrupted, ResultKept

if TYPE_CHECKING:
    from ..base.options import Model


@dataclass
class Batch:
    """The results of a batch, in the order of its tasks (None for a task that did not
    finish because the batch was interrupted)."""

    results: list
    retried: list = field(default_factory=list)  # {"task": i, "times": k} of rerun tasks
    workers: int = 0  # 0: this process
    wall_s: float = 0.0
    interrupted: bool = False  # Ctrl-C: ``results`` holds what had finished


def default_workers() -> int:
    """One worker per core the process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


_ADDRESS = re.compile(
    r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:]+\]|[A-Za-z0-9_.-]+):\d{1,5}$"
)
CONNECT_TIMEOUT = 10  # [s] for a --scheduler to answer


def check_cluster(workers=None, scheduler=None) -> None:
    """Refuse a malformed scheduler address and more local workers than cores."""
    if scheduler is not None and not _ADDRESS.match(str(scheduler)):
        raise InputError(
            f"--scheduler {scheduler!r} is not a Dask scheduler address; write "
            "tcp://HOST:PORT (as `dask scheduler` prints it, e.g. tcp://10.0.0.5:8786)"
        )
    cores = default_workers()
    if scheduler is None and workers is not None and workers > cores:
        raise InputError(
            f"--workers {workers}: this machine has {cores} cores; a local cluster of more "
            f"workers than cores only multiplies memory (each compiles its own programs): "
            f"use at most {cores}, or --scheduler for more machines"
        )


@contextlib.contextmanager
def _ignoring_interrupts():
    """Start worker processes with Ctrl-C ignored (they inherit it), so that an interrupt
    reaches this process alone, which stops them: no traceback from every worker."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _client(stack, workers, scheduler):
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return stack.enter_context(Client(scheduler, timeout=CONNECT_TIMEOUT))
        except (OSError, TimeoutError) as err:
            raise InputError(
                f"--scheduler {scheduler}: no Dask scheduler answered within "
                f"{CONNECT_TIMEOUT} s ({type(err).__name__}); start one with `dask scheduler` "
                "or leave out --scheduler to run on this machine"
            ) from None
    n = default_workers() if workers is None else int(workers)
    with _ignoring_interrupts():
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        )
    stack.callback(_close_quietly, cluster)
    return stack.enter_context(Client(cluster))


def _close_quietly(cluster) -> None:
    with contextlib.suppress(Exception):
        cluster.close(timeout=10)


def _import(names) -> None:
    """Import these modules (a worker's first task, while this process runs its own)."""
    for name in names:
        importlib.import_module(name)


def run_batch(
    fn,
    tasks,
    *,
    workers=0,
    scheduler=None,
    progress=False,
    desc="fits",
    here_first=False,
    imports=(),
) -> Batch:
    """Run ``fn(task)`` for every task; see the module's description.

    ``workers`` 0 runs in this process; ``None`` one worker per core; ``scheduler`` the
    address of a running Dask scheduler (its workers need crater_infer installed).
    ``here_first`` runs the first task in this process before the local workers start on
    the rest: they share this machine's compiled-program cache, so its programs are
    compiled once (with every core), not by each worker side by side; meanwhile each local
    worker imports ``fn``'s module and ``imports`` (what the tasks import as they run).
    Interrupted (Ctrl-C), it returns what had finished (``interrupted`` set).
    """
    check_cluster(workers, scheduler)
    t0 = time.perf_counter()
    tasks = list(tasks)
    if scheduler is None and workers == 0:
        out = [None] * len(tasks)
        with progress_bar(progress, len(tasks), desc, unit="fit") as bar:
            try:
                for i, task in enumerate(tasks):
                    out[i] = fn(task)
                    bar.update(1)
            except KeyboardInterrupt:
                return Batch(out, [], 0, time.perf_counter() - t0, interrupted=True)
        return Batch(out, [], 0, time.perf_counter() - t0)
    from distributed import as_completed, wait

    ahead = 1 if here_first and scheduler is None and len(tasks) > 1 else 0
    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(progress_bar(progress, len(tasks), desc, unit="fit"))
        client = _client(stack, workers, scheduler)
        addresses = list(client.scheduler_info(n_workers=-1)["workers"])
        n_workers = len(addresses)
        first, warming = [], []  # (futures kept: a forgotten one is cancelled)
        if ahead:  # the workers import while the first task runs here
            names = (fn.__module__, *imports)
            for w in addresses:
                only = {"workers": [w], "allow_other_workers": False}
                warming.append(client.submit(_import, names, pure=False, **only))
        try:
            first = [fn(t) for t in tasks[:ahead]]
        except KeyboardInterrupt:
            return Batch([None] * len(tasks), [], n_workers, time.perf_counter() - t0, True)
        bar.update(ahead)
        # the workers' imports finished before any task reaches them: a task unpickled in
        # one thread while another thread imports xarray meets a half-imported module
        wait(warming)
        token = uuid.uuid4().hex[:8]
        keys = [f"crater-infer-{desc}-{token}-{i}" for i in range(ahead, len(tasks))]
        futures = [client.submit(fn, t, key=k, pure=False) for t, k in zip(tasks[ahead:], keys)]
        interrupted = False
        try:
            for _ in as_completed(futures):
                bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
        if interrupted:
            results = [f.result() if f.status == "finished" else None for f in futures]
            client.cancel([f for f in futures if f.status != "finished"])
            wall = time.perf_counter() - t0
            return Batch(first + results, [], n_workers, wall, interrupted=True)
        results = client.gather(futures)  # raises the first task's error, if any
        reruns = client.run_on_scheduler(_suspicious, keys=keys)
        retried = [
            {"task": i + ahead, "times": reruns[k]} for i, k in enumerate(keys) if reruns.get(k)
        ]
        return Batch(first + results, retried, n_workers, time.perf_counter() - t0)


def _suspicious(dask_scheduler, keys):
    """How many times each task was rerun because its worker died (on the scheduler)."""
    return {k: dask_scheduler.tasks[k].suspicious for k in keys if k in dask_scheduler.tasks}


def _fit_task(task) -> dict:
    """A batch task: one campaign fitted (and its DataTree written) in a worker."""
    from ..base.config import enable_compilation_cache
    from ..inference import fit

    enable_compilation_cache(quiet=True)
    from ..base.options import model_of

    campaign, model, kwargs, path = task
    model = model_of(model)  # a record, or a law's name
    if model.law not in ph.LAWS:  # a law of the campaign's own laws file, on a worker
        from ..campaign import load_laws

        load_laws(campaign)
    t = time.perf_counter()
    f = fit(campaign, model, **kwargs)
    kept = None
    if path is not None:
        try:
            f.save(path)
        except ResultKept as err:  # a full disk: the fit is kept elsewhere, and said
            kept = str(err.kept)
    d = f.diagnostics
    return {
        "campaign": str(campaign),
        "impacts": int(f.attrs.get("campaign_n_impacts", 0)),
        "observables": list(f.spec.observables),
        "parameters": {k: {"mean": v["mean"], "sd": v["sd"]} for k, v in f.parameters.items()},
        "ok": d.ok,
        "max_r_hat": d.max_r_hat,
        "warnings": [str(w) for w in d.findings],
        "seconds": time.perf_counter() - t,
        "file": None if path is None else Path(path).name,
        **({"kept_as": kept} if kept else {}),
    }


def _names(campaigns) -> list[str]:
    """A file name for each campaign's fit: its folder or file name, made unique within the
    run (a/dc.csv, b/dc.csv and c/dc-2.csv: dc, dc-2 and dc-2-2, never two on one file)."""
    out: list[str] = []
    for c in campaigns:
        stem = Path(str(c)).stem or "campaign"
        name, k = stem, 2
        while name in out:
            name, k = f"{stem}-{k}", k + 1
        out.append(name)
    return out


def common_widths(campaigns, observables=None) -> dict:
    """The rows of each observation block (and of the impacts and E* configurations) of
    the largest campaign: padded to these, every campaign of a batch has the same shapes.

    Every campaign is read here, before any fit: a bad file stops the batch before it starts.
    """
    from ..campaign import load_campaign
    from ..models import observables_of
    from ..models.data import build_data

    widths: dict = {}
    for c in campaigns:
        ds = load_campaign(c)
        found = tuple(b for b in observables_of(ds) if observables is None or b in observables)
        counts = build_data(ds, found, pad=False)[3]
        for k, v in counts.items():
            widths[k] = max(widths.get(k, 0), v)
    return widths


def fit_many(
    campaigns,
    model: "Model | str" = "sh",
    *,
    out=None,
    force=False,
    workers=0,
    scheduler=None,
    progress=False,
    **fit_kwargs,
) -> dict:
    """Fit ``model`` (a :class:`~crater_infer.base.options.Model` record or a law's name)
    to every campaign (paths), one compiled model per structure.

    Returns a summary: one row per campaign (its constants' means and sds, diagnostics,
    time), the workers used, the tasks rerun after a worker died, and the wall time. With
    ``out`` a folder, each fit's DataTree (``NAME.nc``) and ``summary.json`` are written
    there, atomically: all of them or nothing. ``fit_kwargs`` are
    :func:`crater_infer.fit`'s (``sampling=`` a record, or its fields; the model's fields
    as shortcuts), every fit's.
    """
    from ..base.options import MODEL_FIELDS, model_of

    shortcuts = {k: fit_kwargs.pop(k) for k in MODEL_FIELDS if k in fit_kwargs}
    model = model_of(model, **shortcuts)
    campaigns = [str(c) for c in campaigns]
    if not campaigns:
        raise InputError("give at least one campaign to fit")
    if out is not None:
        check_writable(out, force, directory=True, inputs=campaigns)
    fit_kwargs.setdefault("widths", common_widths(campaigns, model.observables))
    names = _names(campaigns)
    with contextlib.ExitStack() as stack:
        tmp = None
        if out is not None:
            tmp = stack.enter_context(
                atomic_path(out, force=force, directory=True, inputs=campaigns)
            )
        tasks = [
            (c, model, fit_kwargs, None if tmp is None else str(Path(tmp) / f"{n}.nc"))
            for c, n in zip(campaigns, names)
        ]
        batch = run_batch(
            _fit_task, tasks, workers=workers, scheduler=scheduler, progress=progress, desc="fits"
        )
        done = [r for r in batch.results if r is not None]
        if batch.interrupted and (tmp is None or not done):
            raise KeyboardInterrupt
        summary = {
            "model": model.law,
            "campaigns": done,
            "interrupted": batch.interrupted,
            "workers": batch.workers,
            "retried": batch.retried,
            "wall_s": batch.wall_s,
        }
        if tmp is not None:
            for c, n in zip(campaigns, names):  # a fit interrupted while it was written
                if not any(r["campaign"] == c for r in done):
                    (Path(tmp) / f"{n}.nc").unlink(missing_ok=True)
            if any("kept_as" in r for r in done):  # the disk filled: keep it all elsewhere
                _keep_elsewhere(Path(tmp), out, done, summary)
            (Path(tmp) / "summary.json").write_text(json.dumps(jsonable(summary), indent=2))
    if batch.interrupted:
        raise Interrupted(
            f"interrupted; the {len(done)} finished fits of {len(campaigns)} were saved in {out}"
        )
    return summary


def _keep_elsewhere(tmp: Path, out, done, summary) -> None:
    """Move what a batch wrote into the rescue folder, with its summary, and say where."""
    import os
    import shutil

    from ..base.atomic import rescue_folder

    kept = rescue_folder() / f"crater-infer-{os.getpid()}-{Path(out).name}"
    kept.mkdir(parents=True, exist_ok=True)
    for r in done:
        if "kept_as" in r:
            shutil.move(r.pop("kept_as"), kept / r["file"])
        elif r["file"] and (tmp / r["file"]).exists():
            shutil.move(tmp / r["file"], kept / r["file"])
    (kept / "summary.json").write_text(json.dumps(jsonable(summary), indent=2))
    raise ResultKept(
        f"{out} could not be written (no space left?); the {len(done)} fits and their "
        f"summary were saved in {kept}",
        kept,
    )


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
