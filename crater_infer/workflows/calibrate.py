"""Simulation-based calibration of a model: its priors, simulator, likelihood and sampler.

Each of ``n`` simulations draws the constants from the prior, simulates a campaign with
the package's own simulator on a campaign's design (its impacts' liquids, beds, drop sizes
and release heights), fits the model to it and ranks the drawn constant among the
posterior draws (Talts et al. 2018). Where everything is consistent the ranks are uniform;
the test is the ECDF of the ranks' PIT values against the uniform one, inside a
simultaneous band (Säilynoja, Bürkner & Vehtari 2022, the envelope of
``arviz_stats.ecdf_utils.ecdf_pit``), per parameter; central posterior intervals are also
checked for their coverage at several levels.

The simulator adds log-normal scatter of the drawn ``sigma_*`` (and no profilometer
resolution or height error, which the likelihood does not model), so the simulations come
from the model itself unless ``noise_scale`` or ``prior_scale`` deliberately make them
differ: noise ``noise_scale`` times the likelihood's, or a fit whose priors are
``prior_scale`` times narrower than the prior the constants are drawn from.
"""

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import physics as ph
from .. import plots
from .._version import __version__
from ..base.atomic import jsonable, write_result
from ..base.options import CALIBRATION, METHOD_NAMES, Model, Sampling, model_of, option
from ..errors import InputError
from .batch import run_batch

LEVELS = (0.5, 0.8, 0.9, 0.95)  # central posterior intervals checked for coverage
RANK_DRAWS = 99  # posterior draws a truth is ranked among (ranks 0 to 99)
FAMILY_LEVEL = 0.95  # a calibrated model passes every parameter's test with this probability
MAX_N = 100_000  # simulations one calibration may hold
MIN_N = 10  # fewer simulations detect nothing: noise 1.5x fails sigma_Dc only from n = 10
SECONDS_PER_FIT = 1.2  # measured: NUTS on quarter-demo's 192 impacts (benchmarks.calibration)
COMPILE_SECONDS = 30.0  # measured: the first fit of a worker, compiling


def band_level(n_parameters: int) -> float:
    """Each parameter's simultaneous band (Bonferroni over the parameters), so that the
    verdict over all of them holds at FAMILY_LEVEL."""
    return 1 - (1 - FAMILY_LEVEL) / max(1, n_parameters)


def expected_seconds(n: int, impacts: int, workers: int, method: str) -> float:
    """A rough wall time of a calibration, from the measured cost of one fit."""
    from ..inference.samplers import METHODS

    mcmc = METHODS[method].mcmc
    per_fit = SECONDS_PER_FIT * max(impacts, 50) / 192 * (1.0 if mcmc else 0.3)
    return COMPILE_SECONDS + n * per_fit / max(1, workers)


DESIGN = "quarter-demo"  # the bundled campaign whose design is simulated by default
PER_TASK = 5  # simulations per task of a batch (a dead worker loses at most these)


@dataclass(frozen=True)
class Setting:
    """What every simulation of one calibration shares (picklable, sent to workers)."""

    model: str
    design: Any  # the design campaign (xarray.Dataset): its impacts and transitions
    table: Any  # its impacts as the simulator's design table (pandas.DataFrame)
    observables: tuple
    fit_priors: dict
    sampling: Sampling  # every simulation's fit's (its seed the first simulation's)
    noise_scale: float
    widths: dict  # every simulation padded to these rows: one compilation for all
    pool: tuple = ()  # the fit's pool= entries (a prefactor by label, label:Obs scales)
    groups: dict = field(default_factory=dict)  # label -> its groups, in the fit's order
    materials: dict | None = None  # the design's own liquids and beds


@dataclass
class Calibration:
    """The result of :func:`calibrate`: per simulation and per parameter, and the verdict."""

    dataset: Any  # xarray.Dataset: truth, rank, mean, sd, covered (sim, parameter[, level])
    summary: dict  # per parameter: passed, worst ECDF excursion, coverage per level
    bands: dict = field(default_factory=dict, repr=False)  # parameter -> ecdf_pit's arrays
    figures: dict = field(default_factory=dict, repr=False)

    @property
    def passed(self) -> bool:
        return self.summary["passed"]

    def table(self) -> str:
        s = self.summary
        wide = max(14, *(len(name) + 2 for name in s["parameters"]))
        lines = [
            f"SBC of {s['model']} ({s['method']}) on the design of {s['design']}: "
            f"{s['n_ok']} of {s['n']} simulations, ranks among {RANK_DRAWS} draws, "
            f"{s['wall_s']:.0f} s",
            f"{'parameter':<{wide}}{'ECDF':>8}{'band':>8}"
            + "".join(f"{f'{int(100 * lv)}%':>7}" for lv in LEVELS)
            + "  verdict",
        ]
        for name, p in s["parameters"].items():
            cov = "".join(f"{p['coverage'][str(lv)]:>7.2f}" for lv in LEVELS)
            verdict = "pass" if p["passed"] else "FAIL"
            lines.append(
                f"{name:<{wide}}{p['ecdf_excursion']:>8.3f}{p['band_halfwidth']:>8.3f}"
                f"{cov}  {verdict}"
            )
        level = f"{100 * s['envelope']:.2f}".rstrip("0").rstrip(".")
        lines.append(
            f"each parameter's band holds {level}% of a calibrated model's ECDFs (Bonferroni over "
            f"{len(s['parameters'])} parameters: all pass with probability "
            f"{100 * s['family_level']:.0f}%)"
        )
        lines.append(
            "calibrated: every parameter's rank ECDF inside its simultaneous band"
            if self.passed
            else "NOT calibrated: "
            + ", ".join(n for n, p in s["parameters"].items() if not p["passed"])
        )
        if s["retried"]:
            lines.append(f"rerun after a worker died: tasks {[r['task'] for r in s['retried']]}")
        return "\n".join(lines)

    def save(self, folder, force=False, inputs=()) -> Path:
        """Write sbc.nc, summary.json and the figures (PNG) into ``folder``, atomically."""

        def write(tmp):
            self.dataset.to_netcdf(tmp / "sbc.nc")
            (tmp / "summary.json").write_text(json.dumps(jsonable(self.summary), indent=2))
            from ..plots.style import own_settings

            for name, fig in self.figures.items():
                with own_settings():
                    fig.savefig(tmp / f"{name}.png", dpi=150, bbox_inches="tight")

        path = write_result(folder, write, force=force, directory=True, inputs=inputs)
        self.close_figures()
        return path

    def close_figures(self) -> None:
        import matplotlib.pyplot as plt

        for fig in self.figures.values():
            plt.close(fig)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _design(ds, labels=()):
    """The design campaign's impacts as the simulator's design table (with the columns of
    the labels a pooled model groups by)."""
    import pandas as pd

    if not np.all(np.isfinite(ds.h.values)):
        raise InputError(
            "the design campaign gives some impacts by E or U, not h: SBC simulates release "
            "heights; give a campaign with an h column for every impact"
        )
    run = ds.run.values.astype(str) if "run" in ds.coords else np.full(ds.sizes["impact"], "r")
    return pd.DataFrame(
        {
            "liquid": ds.liquid.values.astype(str),
            "grain": ds.grain.values.astype(str),
            "run": run,
            "D": ds.D.values,
            "h": ds.h.values,
            **{label: ds[label].values.astype(str) for label in labels},
        }
    )


def _draw_levels(setting: "Setting", truths: list[dict], seed: int) -> list[dict]:
    """Each simulation's group levels of a pooled model, drawn from their population:
    ``z`` standard normal per group, and the levels a fit reports, ranked beside the global
    constants (``C_session[s1]`` = C exp(tau z), ``scale_Dc_session[s1]`` = exp(tau z))."""
    from ..models.crater import scale_keys, split_pool

    labels, scales = split_pool(setting.pool)
    pre = ph.get_law(setting.model).prefactor
    rng = np.random.Generator(np.random.PCG64(seed + 7919))
    out = []
    for truth in truths:
        levels = {}
        for label in labels:
            z = rng.standard_normal(len(setting.groups[label]))
            for g, zg in zip(setting.groups[label], z):
                levels[f"z_{label}[{g}]"] = float(zg)
                levels[f"{pre}_{label}[{g}]"] = truth[pre] * math.exp(truth[f"tau_{label}"] * zg)
        for key, label, _ in scale_keys(scales):
            z = rng.standard_normal(len(setting.groups[label]))
            for g, zg in zip(setting.groups[label], z):
                levels[f"z_scale_{key}[{g}]"] = float(zg)
                levels[f"scale_{key}[{g}]"] = math.exp(truth[f"tau_scale_{key}"] * zg)
        out.append(levels)
    return out


def _simulate(setting: "Setting", i: int, params: dict, noise: dict, levels: dict):
    """(impacts, transitions) of simulation ``i``: the package's simulator on the design;
    a pooled prefactor simulated group by group at its level, a pooled measurement scale
    applied to the sizes it names."""
    import pandas as pd

    from ..campaign.simulate import simulate
    from ..models.crater import scale_keys, split_pool

    labels, scales = split_pool(setting.pool)
    table, seed = setting.table, setting.sampling.seed + i
    run: dict[str, Any] = {
        "design": table,
        "seed": seed,
        "noise": noise,
        "materials": setting.materials,
    }
    if not labels:
        impacts, transitions, _ = simulate(setting.model, params, **run)
    else:  # one simulation per combination of groups, at its prefactor
        pre = ph.get_law(setting.model).prefactor
        keys = table[list(labels)].astype(str).agg("\x1f".join, axis=1)
        parts = []
        for k, (key, rows) in enumerate(table.groupby(keys, sort=True).groups.items()):
            groups = str(key).split("\x1f")
            offset = sum(
                math.log(levels[f"{pre}_{label}[{g}]"] / params[pre])
                for label, g in zip(labels, groups)
            )
            at = {**params, pre: params[pre] * math.exp(offset)}
            sub = table.loc[rows]
            part, _, _ = simulate(
                setting.model, at, **{**run, "design": sub, "seed": seed * 1009 + k}
            )
            part.index = sub.index
            parts.append(part)
        impacts, transitions = pd.concat(parts).sort_index(), None
    for key, label, names in scale_keys(scales):
        factor = np.array([levels[f"scale_{key}[{g}]"] for g in table[label].astype(str)])
        for b in names:
            impacts[b] = impacts[b].to_numpy() * factor
    return impacts, transitions


def _narrow(spec: dict, factor: float) -> dict:
    """A prior ``factor`` times as wide about its centre (1: unchanged)."""
    out = {k: v for k, v in spec.items() if k != "reason"}
    if factor == 1 or out["dist"] == "fixed":
        return out
    if out["dist"] == "uniform":
        mid, half = (out["low"] + out["high"]) / 2, (out["high"] - out["low"]) / 2
        out["low"], out["high"] = mid - factor * half, mid + factor * half
    else:
        out["scale"] = factor * out["scale"]
    return out


def _draw_truths(priors: dict, n: int, seed: int) -> list[dict]:
    import jax

    from ..models.priors import distribution

    keys = jax.random.split(jax.random.PRNGKey(seed), len(priors))
    values = {}
    for key, (name, spec) in zip(keys, priors.items()):
        d = distribution(spec)
        values[name] = (
            np.full(n, float(spec["value"])) if d is None else np.asarray(d.sample(key, (n,)))
        )
    return [{k: float(v[i]) for k, v in values.items()} for i in range(n)]


def _observed(design, impacts, transitions, observables):
    """The design campaign with the simulated observations in place of its own.

    Built in memory, not written and read back: a prior draw may give craters the file
    reader would refuse as implausible (a depth above its diameter at a 60% scatter), and
    calibration must cover every draw of the prior.
    """
    measured = [n for n, o in ph.OBSERVABLES.items() if o.table == "impacts"]
    drop = (*measured, *(f"{n}_err" for n in ph.SIZES), "h_err", "D_err")
    ds = design.drop_vars([v for v in drop if v in design])
    for b in ph.SIZES:
        if b in observables:
            ds[b] = ("impact", np.asarray(impacts[b].values, dtype=float))
    if "morphology" in observables:
        ds["morphology"] = ("impact", np.asarray(impacts["morphology"].values).astype(str))
    if "Estar" in observables:
        values = []
        for tl, tg, tD in zip(
            design.transition_liquid.values,
            design.transition_grain.values,
            design.transition_D.values,
        ):
            same = transitions[(transitions.liquid == tl) & (transitions.grain == tg)]
            values.append(float(same.Estar.values[np.argmin(np.abs(same.D.values - tD))]))
        ds = ds.drop_vars([v for v in ("Estar_err",) if v in ds])
        ds["Estar"] = ("transition", np.asarray(values))
    return ds


def _one(setting: Setting, i: int, truth: dict) -> dict:
    """Simulate campaign ``i`` at ``truth``, fit it, rank the truth among the draws."""
    from ..inference import fit

    noise = {k: v * setting.noise_scale for k, v in truth.items() if k.startswith("sigma_")}
    noise |= {"resolution_plane": 0.0, "resolution_depth": 0.0, "h_rel": 0.0}
    levels = {k: v for k, v in truth.items() if "[" in k}
    params = {
        k: v for k, v in truth.items() if not k.startswith(("sigma_", "tau_")) and "[" not in k
    }
    out = {"i": i, "ok": False, "error": ""}
    try:
        impacts, transitions = _simulate(setting, i, params, noise, levels)
    except InputError as err:  # e.g. no physical E* at these constants
        out["error"] = str(err)
        return out
    ds = _observed(setting.design, impacts, transitions, setting.observables)
    t = time.perf_counter()
    try:
        f = fit(
            ds,
            setting.model,
            sampling=setting.sampling.but(seed=setting.sampling.seed + i, progress=False),
            priors=setting.fit_priors,
            observables=setting.observables,
            pool=setting.pool,
            widths=setting.widths,
            sensitivity=False,  # the ranks are the check here
            pointwise=False,  # nor predictive draws or residuals
            compiled_gradient=True,  # compiled once a worker, the modes of hundreds of fits
        )
    except InputError as err:  # e.g. a draw whose campaign has no depth in the bounce window
        out["error"] = f"not fitted: {str(err).splitlines()[0]}"
        return out
    except Exception as err:  # noqa: BLE001  (one failed fit never aborts the batch)
        out["error"] = f"the fit failed: {type(err).__name__}: {str(err).splitlines()[0][:200]}"
        return out
    out["seconds"] = time.perf_counter() - t
    post = f.datatree.posterior
    names = [k for k in truth if not k.startswith("z_")]  # ranked: constants and levels
    flat = {k: _draws(post, k) for k in names}
    pick = np.linspace(0, flat[names[0]].size - 1, RANK_DRAWS).astype(int)
    out.update(
        ok=True,
        fit_ok=f.diagnostics.ok,
        rank=[int(np.sum(flat[k][pick] < truth[k])) for k in names],
        mean=[float(flat[k].mean()) for k in names],
        sd=[float(flat[k].std()) for k in names],
        covered=[
            [
                bool(
                    np.quantile(flat[k], (1 - lv) / 2)
                    <= truth[k]
                    <= np.quantile(flat[k], (1 + lv) / 2)
                )
                for lv in LEVELS
            ]
            for k in names
        ],
    )
    return out


def _draws(post, name: str) -> np.ndarray:
    """The flat posterior draws of ``name``: a constant, or a group's level
    (``C_session[s1]``)."""
    base, _, group = name.partition("[")
    values = post[base]
    if group:
        dim = next(d for d in values.dims if d not in ("chain", "draw"))
        values = values.sel({dim: group.rstrip("]")})
    return np.asarray(values.values).reshape(-1)


def _run_task(task) -> list[dict]:
    """A batch task: a few simulations in one worker (its compiled programs reused)."""
    from ..base.config import enable_compilation_cache

    enable_compilation_cache()
    setting, items = task
    return [_one(setting, i, truth) for i, truth in items]


def _simulated(model, observables, pool) -> Model:
    """The model record calibrate fits (the shortcuts applied): one it can simulate."""
    record = model_of(model, observables=observables, pool=pool)
    if record.likelihood != "lognormal" or record.eiv or record.priors:
        raise InputError(
            "calibrate simulates from the law's default priors with the lognormal scatter and "
            "exact inputs: give a model without likelihood, eiv or priors"
        )
    return record


def calibrate(
    model: Model | str = "sh",
    n=200,
    *,
    design=None,
    sampling: Sampling | None = None,
    observables=None,
    prior_scale=1.0,
    noise_scale=1.0,
    workers=None,
    scheduler=None,
    progress=False,
    say=None,
    pool=None,
    **options,
) -> Calibration:
    """Simulation-based calibration of ``model`` (see the module's description): a
    :class:`~crater_infer.base.options.Model` record (its law, observables and pool; the
    simulations are drawn from the law's default priors, with the lognormal scatter) or a
    law's name.

    ``design`` is a campaign (path or Dataset) whose impacts are simulated (default the
    bundled ``quarter-demo``); ``sampling`` how each simulation is fitted (a
    :class:`~crater_infer.base.options.Sampling` record, by default ``CALIBRATION``: 2 x
    500 draws; or its fields as keyword ``options``: ``method``, ``chains``, ``draws``,
    ``seed``...; ``seed`` also seeds the simulations); ``observables`` those simulated
    and fitted (default all the design measured);
    ``workers``/``scheduler`` as in :func:`crater_infer.workflows.batch.run_batch`.
    ``pool`` as :func:`crater_infer.fit` takes it (``("session",)``, ``("session:Dc",)``):
    each simulation draws the groups' levels of the design's labels from their population
    and the levels are ranked beside the constants.
    """
    import xarray as xr

    from ..base.paths import data_dir
    from ..campaign import load_campaign
    from ..inference.fit import check_budget
    from ..inference.problem import build_problem

    sampling = (CALIBRATION if sampling is None else sampling).but(**options)
    method, chains, draws = sampling.method, sampling.chains, sampling.draws
    seed = sampling.seed
    record = _simulated(model, observables, pool)
    model = record.law
    if not (isinstance(n, int) and n >= MIN_N):
        raise InputError(
            f"--n {n!r}: SBC with fewer than {MIN_N} simulations cannot detect a miscalibration "
            f"(the simulator's noise 1.5 times the likelihood's fails only from n = {MIN_N}); "
            f"use --n {MIN_N} or more (200 for a verdict)"
        )
    if n > MAX_N:
        raise InputError(
            f"{option('n', n)}: at most {MAX_N:,} simulations (each one's truths, ranks and "
            f"coverage are kept in memory, and {MAX_N:,} take about "
            f"{_duration(expected_seconds(MAX_N, 192, 2, 'nuts'))} on 2 cores); run "
            "several calibrations with other --seed values instead"
        )
    for name, v in (("prior scale", prior_scale), ("noise scale", noise_scale)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"the {name} must be a positive number (got {v})")
    if method not in METHOD_NAMES:
        raise InputError(f"unknown method {method!r}; use nuts, laplace or svi")
    if ph.get_law(model).origin != ph.laws.SHIPPED and (workers != 0 or scheduler):
        raise InputError(
            f"{model!r} is a law registered in this process; Dask workers do not know it: "
            "calibrate it with workers=0"
        )
    where = design if design is not None else data_dir() / DESIGN
    ds = design if isinstance(design, xr.Dataset) else load_campaign(where)
    problem = build_problem(ds, record)
    if problem.spec.pool and {"Estar", "morphology"} & set(problem.spec.observables):
        raise InputError(
            "SBC of a pooled prefactor with E* observed (morphology labels, transitions.csv: "
            "E* is solved per liquid, bed and drop size, at the population's prefactor where "
            "a group varies within them) is not supported: calibrate the sizes alone "
            f"({option('observables', 'Dc,dc,Dg')}) or pool a measurement scale"
        )
    check_budget(problem, chains, draws)  # before hundreds of fits refuse it one by one
    from .batch import check_cluster, default_workers

    check_cluster(workers, scheduler)
    local = 1 if workers == 0 else default_workers() if workers is None else workers
    expected = expected_seconds(n, ds.sizes["impact"], local, method)
    if say is not None:
        say(
            f"{n} simulations on the design of {Path(str(where)).name} "
            f"({ds.sizes['impact']} impacts): expected about {_duration(expected)} "
            f"(measured about {SECONDS_PER_FIT} s a fit of 192 impacts by NUTS on 2 cores); "
            "Ctrl-C keeps what finished"
        )
    spec = problem.spec
    priors = {k: v for k, v in problem.priors.items() if v["dist"] != "fixed"}
    fit_priors = {k: _narrow(v, 1.0 / prior_scale) for k, v in problem.priors.items()}
    fit_priors = {k: v for k, v in fit_priors.items() if v["dist"] != "fixed"}
    # the design's rows (impacts, transitions, E* configurations) are every simulation's;
    # only the sizes measured in a simulation vary: padded to the number of impacts
    widths = {
        **problem.counts,
        **{n: ds.sizes["impact"] for n, o in ph.OBSERVABLES.items() if o.table == "impacts"},
    }
    setting = Setting(
        model,
        ds,
        _design(ds, spec.labels()),
        spec.observables,
        fit_priors,
        sampling,
        noise_scale,
        widths,
        pool=problem.spec.pool_entries(),
        groups={  # in the fit's order (its groups' coordinate: the sorted names)
            label: [str(g) for g in np.unique(ds[label].values.astype(str))]
            for label in problem.spec.labels()
        },
        materials=json.loads(ds.attrs.get("materials", "") or "null"),
    )
    truths = _draw_truths(priors, n, seed)
    if setting.pool:
        truths = [t | levels for t, levels in zip(truths, _draw_levels(setting, truths, seed))]
    items = list(enumerate(truths))
    # in this process one simulation a task, so that Ctrl-C keeps every finished one
    # (and the first alone, run here: its programs, compiled once, load in every worker)
    per_task = 1 if workers == 0 and scheduler is None else PER_TASK
    tasks = [(setting, items[:1])] + [
        (setting, items[k : k + per_task]) for k in range(1, n, per_task)
    ]
    t0 = time.perf_counter()
    batch = run_batch(
        _run_task,
        tasks,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="SBC",
        here_first=True,
        imports=("crater_infer.inference", "crater_infer.campaign.simulate", "arviz_stats"),
    )
    wall = time.perf_counter() - t0
    rows = [r for task in batch.results if task is not None for r in task]
    ranked = [k for k in truths[0] if not k.startswith("z_")]
    return _summarise(rows, truths, ranked, setting, str(where), prior_scale, batch, wall)


def _summarise(rows, truths, names, setting, where, prior_scale, batch, wall):
    import xarray as xr
    from arviz_stats.ecdf_utils import ecdf_pit

    ok = [r for r in rows if r["ok"]]
    failed = [r for r in rows if not r["ok"]]
    if len(ok) < 2 and batch.interrupted:
        raise KeyboardInterrupt
    if len(ok) < 2:
        raise InputError(
            f"only {len(ok)} of {len(rows)} simulations could be fitted"
            + (f" ({failed[0]['error']})" if failed else "")
        )
    rank = np.array([r["rank"] for r in ok])  # (sims, parameters)
    covered = np.array([r["covered"] for r in ok])  # (sims, parameters, levels)
    rng = np.random.default_rng(setting.sampling.seed)
    pit = (rank + rng.uniform(size=rank.shape)) / (RANK_DRAWS + 1)  # exactly uniform if calibrated
    parameters, bands = {}, {}
    envelope = band_level(len(names))
    for j, name in enumerate(names):
        x, ecdf, lo, hi = bands[name] = ecdf_pit(
            pit[:, j],
            envelope,
            n_simulations=1000,
            rng=np.random.default_rng(setting.sampling.seed + j),
        )
        parameters[name] = {
            "passed": bool(np.all((ecdf >= lo - 1e-12) & (ecdf <= hi + 1e-12))),
            "ecdf_excursion": float(np.max(np.abs(ecdf - x))),
            # the band's half-width where the ECDF strays furthest
            "band_halfwidth": float((hi - lo)[np.argmax(np.abs(ecdf - x))] / 2),
            "coverage": {str(lv): float(covered[:, j, k].mean()) for k, lv in enumerate(LEVELS)},
        }
    idx = [r["i"] for r in ok]
    dataset = xr.Dataset(
        {
            "truth": (("sim", "parameter"), np.array([[truths[i][k] for k in names] for i in idx])),
            "rank": (("sim", "parameter"), rank),
            "pit": (("sim", "parameter"), pit),
            "mean": (("sim", "parameter"), np.array([r["mean"] for r in ok])),
            "sd": (("sim", "parameter"), np.array([r["sd"] for r in ok])),
            "covered": (("sim", "parameter", "level"), covered),
            "fit_seconds": ("sim", np.array([r["seconds"] for r in ok])),
            "fit_ok": ("sim", np.array([r["fit_ok"] for r in ok])),
        },
        coords={"sim": idx, "parameter": names, "level": list(LEVELS)},
    )
    summary = {
        "model": setting.model,
        "method": setting.sampling.method,
        "design": where,
        "blocks": list(setting.observables),
        "n": len(rows),
        "n_ok": len(ok),
        "not_simulated": [{"sim": r["i"], "why": r["error"]} for r in failed],
        "rank_draws": RANK_DRAWS,
        "envelope": envelope,
        "family_level": FAMILY_LEVEL,
        "interrupted": batch.interrupted,
        "levels": list(LEVELS),
        "prior_scale": prior_scale,
        "noise_scale": setting.noise_scale,
        "seed": setting.sampling.seed,
        "chains": setting.sampling.chains,
        "draws": setting.sampling.draws,
        "workers": batch.workers,
        "retried": batch.retried,
        "wall_s": wall,
        "seconds_per_fit": float(np.mean([r["seconds"] for r in ok])),
        "fits_failing_checks": int(sum(not r["fit_ok"] for r in ok)),
        "parameters": parameters,
        "passed": all(p["passed"] for p in parameters.values()),
        "version": __version__,
    }
    dataset.attrs.update(
        model=setting.model, method=setting.sampling.method, summary=json.dumps(jsonable(summary))
    )
    result = Calibration(dataset, summary, bands)
    result.figures = plots.calibration(result)
    return result
