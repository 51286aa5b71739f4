"""Fit a campaign: NUTS (default), SVI or a Laplace approximation, into an ArviZ DataTree.

Every method starts from the posterior mode, found by a damped Newton iteration in the
unconstrained space, and its Laplace covariance. NUTS then runs in the metric of that
covariance (a dense mass matrix from the data, not adapted from a handful of warmup
draws, never regularised toward the identity), so the exponent's tiny posterior sd costs
no extra leapfrog steps and chains start inside the typical set even for large campaigns.
"""

import json
import math
import time

import numpy as np

from .. import physics as ph
from ..base.options import (
    DEFAULTS,
    WARMUP_MAX,
    Model,
    Sampling,
    flag,
    model_of,
    option,
    sampling_of,
)
from ..errors import InputError
from .compiles import compiles
from .datatree import build_datatree, fit_attrs, predictive_draws
from .diagnostics import add_log_prior, diagnose, misfit_checks, model_checks, summarise
from .findings import Finding, Kind
from .mode import Derivatives, posterior_mode
from .problem import build_problem
from .result import FitResult, model_record
from .samplers import METHODS, seed_keys
from .transforms import model_transforms

MCSE = DEFAULTS.mcse  # the defaults of every option are crater_infer.base.options's
WARMUP = DEFAULTS.warmup


def what_student_changes(problem, parameters, misfits, seed) -> Finding:
    """What the Student-t likelihood would make of the constants where a fit names values
    its law cannot explain: a Laplace fit of it (seconds), the law's constants and the
    scatter of each observable with such a value, before and after."""
    robust = fit(
        problem.ds,
        # the fit's own model, its priors resolved (campaign.toml's among them)
        model_record(problem.spec, problem.priors).but(likelihood="student"),
        method="laplace",
        draws=500,
        seed=seed,
        sensitivity=False,
        pointwise=False,
    ).parameters
    wild = {f.observable for f in misfits if f.kind is Kind.WILD_VALUE}
    names = [*ph.get_law(problem.spec.law).param_names, *(f"sigma_{b}" for b in sorted(wild))]
    moved = ", ".join(
        f"{n} {parameters[n]['mean']:.4g} -> {robust[n]['mean']:.4g}"
        for n in names
        if n in parameters and n in robust
    )
    return Finding(
        Kind.ROBUST_ALTERNATIVE,
        f"what {option('likelihood', 'student')} changes here (a Laplace fit of it): {moved}; "
        "refit with it to keep it, or correct the rows named above",
    )


def unused_errors(problem) -> list[Finding]:
    """A warning where the campaign gives drop-size or height errors the fit does not use
    (without errors in variables, D and h are taken as exact)."""
    if problem.spec.eiv:
        return []
    given = {
        k: int(np.isfinite(problem.ds[k].values).sum())
        for k in ("D_err", "h_err")
        if k in problem.ds
    }
    given = {k: n for k, n in given.items() if n}
    if not given:
        return []
    what = " and ".join(f"{k} on {n} rows" for k, n in given.items())
    return [
        Finding(
            Kind.UNUSED_ERRORS,
            f"the campaign gives {what}, unused: without errors in variables the drop sizes "
            f"and heights are taken as exact; fit with {flag('eiv')} to carry their "
            "uncertainty into the constants",
        )
    ]


def add_group_constants(dt, problem) -> list[str]:
    """Add each group's prefactor to a pooled fit's posterior (``C_grain`` over ``grain``),
    and each group's measurement scale (``scale_Dc_session`` over ``session``).

    The constant of group g is ``C exp(tau z_g)``; with pooling over liquids and beds, each
    is the constant of that liquid (or bed) at the other's population mean. A group's scale
    ``exp(tau_scale z_scale_g)`` multiplies what it measured of the named observables.
    """
    spec = problem.spec
    if not spec.pool and not spec.scales:
        return []
    post = dt["posterior"].to_dataset()
    added = {}
    if spec.pool:
        pre = ph.get_law(spec.law).prefactor
        for g in spec.pool:
            added[f"{pre}_{g}"] = post[pre] * np.exp(post[f"tau_{g}"] * post[f"z_{g}"])
    for key, _, _ in spec.scale_pools():  # a group's measurement scale, e.g. scale_Dc_session
        added[f"scale_{key}"] = np.exp(post[f"tau_scale_{key}"] * post[f"z_scale_{key}"])
    dt["posterior"] = post.assign(added)
    return list(added)


MEMORY_BUDGET = 4 * 2**30  # bytes a fit's draws may take (of this machine's kind: 24 GiB)


def check_budget(problem, chains: int, draws: int) -> None:
    """Refuse a budget whose draws would not fit in memory, before any work: every draw
    keeps the constants, and per observation a predictive draw and its log likelihood
    (and the prior predictive's, whose 500 draws are counted as more of the same)."""
    rows = sum(int(np.size(v)) for v in problem.obs.values())  # as kept: padded
    real = sum(int(problem.counts.get(b, np.size(v))) for b, v in problem.obs.items())
    per_draw = 8 * (len(problem.spec.parameter_names()) + 3 * rows)
    most = MEMORY_BUDGET // per_draw
    if chains * draws > most:
        raise InputError(
            f"{option('chains', chains)} and {option('draws', draws)} make {chains * draws:,} "
            f"draws, about {chains * draws * per_draw / 2**30:.0f} GiB with this campaign's "
            f"{real:,} observations; at most {most:,} draws in all fit in the "
            f"{MEMORY_BUDGET / 2**30:.0f} GiB a fit may use: give fewer chains or draws"
        )


def _start_programs(problem, compiled_model, sampling, compiled_gradient=False):
    """Every program of a fit, started compiling side by side (in background threads) while
    the mode is found: the sampler's first (the longest to compile), then the forward
    program the mode needs (its values give the Hessian; the gradient program where they
    would not). Returns the method's sampler."""
    sampler = METHODS[sampling.method].prepare(compiled_model, problem, sampling)
    predictive_draws(compiled_model, problem)
    if not Derivatives(compiled_model, problem.data, problem.obs, compiled_gradient).by_values:
        compiled_model.gradient_program(problem.data, problem.obs)
    return sampler


def compile_ahead(campaign, model: Model | str = "sh", *, sampling: Sampling | None = None):
    """Start compiling the programs that ``fit(campaign, model, sampling=sampling)`` runs,
    and return once they are traced (XLA compiles them in background threads; the fit
    then finds them made). A batch of laws fitted one after another (a comparison, a
    report) so compiles the next laws' programs while the first law is fitted, on the
    cores its compilation leaves idle. An unfittable model is left for the fit to refuse."""
    sampling = sampling_of(sampling)
    try:
        problem = build_problem(campaign, model)
        check_budget(problem, sampling.chains, sampling.draws)
        _start_programs(problem, model_transforms(problem), sampling)
    except (InputError, KeyError):  # an unknown method among them
        return


def fit(
    campaign,
    model: Model | str = "sh",
    *,
    sampling: Sampling | None = None,
    priors=None,
    likelihood=None,
    pool=None,
    eiv=None,
    observables=None,
    prior_draws=500,
    widths=None,
    sensitivity=True,
    pointwise=True,
    compiled_gradient=False,
    **options,
) -> FitResult:
    """Fit a crater law to a campaign.

    Parameters
    ----------
    campaign : str, Path or xarray.Dataset
        A campaign: its CSV file or folder, or a campaign loaded by
        :func:`crater_infer.load_campaign`.
    model : Model or str
        What to fit (:class:`crater_infer.base.options.Model`: law, likelihood, pool, eiv,
        observables, priors), or a law's name (``sh``, ``sh-free``, ``sh-derived``,
        ``quarter``, ``spreading``, ``spreading-clanet``, ``power-e``, or one registered)
        with the defaults. The model holds one observation block per observable the
        campaign measured.
    sampling : Sampling, optional
        How to draw (:class:`crater_infer.base.options.Sampling`: method, chains, draws,
        warmup, mcse, target_accept, seed, svi_steps, progress); the defaults if not given.
    priors : dict, optional
        Priors overriding the defaults (and those of ``campaign.toml``), by parameter.
        This and the next four are shortcuts for the fields of ``model``: given (not
        None), each replaces the record's.
    likelihood : {"lognormal", "student"}, optional
        The scatter of each measured size about the law (the record's: ``lognormal``).
    pool : sequence of str, optional
        ``liquid``, ``grain`` or a campaign column such as ``session``: partial pooling of
        the prefactor over its groups; ``label:Obs`` (``session:Dc``) pools a measurement
        scale of one observable instead (the record's: none).
    eiv : bool, optional
        Errors in variables: the true release heights and drop sizes are latent where
        the campaign gives ``h_err`` or ``D_err`` (the energy follows them).
    observables : sequence of str, optional
        Fit only these (e.g. ``("Dc",)``); the record's default is every one the campaign
        measured.
    prior_draws : int
        Draws of the prior predictive.
    widths : dict, optional
        Pads observation blocks to at least so many rows
        (:func:`crater_infer.models.data.build_data`), so that a batch of campaigns whose
        counts differ shares one compilation.
    sensitivity : bool
        Check how far the prior (and the likelihood) move each constant's posterior
        (power-scaling, ``diagnostics.sensitivity``).
    pointwise : bool
        False keeps the draws alone: no log likelihood, no prior or posterior predictive
        draws, no residual checks and no sensitivity check (what simulation-based
        calibration needs).
    compiled_gradient : bool
        Find the mode from the compiled gradient program even where the forward
        program's values would do: it compiles once (about 5 CPU-s), then a mode takes
        0.1 s against 0.4 s, which pays in a batch of fits that shares one compilation.
    **options
        Shortcuts for the fields of ``sampling``, e.g. ``method="laplace"``,
        ``chains=2``, ``draws=500``, ``seed=3``, ``mcse=None`` (NUTS draws all ``draws``
        instead of stopping once every posterior mean's Monte Carlo error is below
        ``mcse`` times its sd), ``target_accept=0.95``, ``svi_steps``, ``progress``.

    Returns
    -------
    FitResult
        The posterior draws (``datatree``), the summary of each constant
        (``parameters``), the checks (``diagnostics``), the run time (``runtime``).

    Examples
    --------
    >>> import crater_infer as ci
    >>> result = ci.fit("data/zhao2015-design", "sh", chains=2, draws=500)  # doctest: +SKIP
    >>> result.parameters["beta"]["median"]  # doctest: +SKIP
    0.17...
    >>> from crater_infer.base.options import Model
    >>> robust = Model("quarter", likelihood="student", pool=("liquid",))
    >>> result = ci.fit("data/quarter-demo", robust, draws=500)  # doctest: +SKIP
    >>> result.model.likelihood, result.model.pool  # doctest: +SKIP
    ('student', ('liquid',))
    """
    record = model_of(
        model,
        priors=priors,
        likelihood=likelihood,
        pool=pool,
        eiv=eiv,
        observables=observables,
    )
    sampling = sampling_of(sampling, **options)
    method, chains, draws = sampling.method, sampling.chains, sampling.draws
    warmup, mcse, seed = sampling.warmup, sampling.mcse, sampling.seed
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    for name, v, low in (("chains", chains, 1), ("draws", draws, 10), ("warmup", warmup, 0)):
        if not isinstance(v, int) or v < low:
            raise InputError(f"{name} must be a whole number of at least {low} (got {v})")
    if warmup > WARMUP_MAX:
        raise InputError(
            f"{option('warmup', warmup)}: at most {WARMUP_MAX:,} warmup iterations a chain "
            "(the step size settles within a few hundred)"
        )
    if mcse is not None and not (isinstance(mcse, (int, float)) and 0 <= mcse < 1):
        raise InputError(f"mcse must be a fraction between 0 and 1, or None (got {mcse!r})")
    sampler = None
    with compiles() as compiled:
        t_start = time.perf_counter()
        problem = build_problem(campaign, record, widths=widths)
        check_budget(problem, chains, draws)
        t_setup = time.perf_counter()
        compiled_model = model_transforms(problem)
        programs_before = set(map(id, compiled_model.programs()))
        how = METHODS[method]
        sampler = _start_programs(problem, compiled_model, sampling, compiled_gradient)
        mode = posterior_mode(problem, compiled_model, gradients=compiled_gradient)
        t_mode = time.perf_counter()
        k_init, k_run, k_ppc, k_prior = seed_keys(seed, 4)
        drawn = how.draw(problem, compiled_model, mode, sampler, (k_init, k_run, k_ppc), sampling)
        sample_stats, extra, posterior = drawn.stats, drawn.extra, drawn.posterior
        if posterior is None:
            posterior = compiled_model.constrain(drawn.flat, problem.data, problem.obs)
        t_sample = time.perf_counter()
        kept = next(iter(posterior.values())).shape[1]  # draws a chain, fewer if stopped early
        dt = build_datatree(
            problem, compiled_model, posterior, sample_stats, k_ppc, k_prior, prior_draws, pointwise
        )
        group_constants = add_group_constants(dt, problem)
        add_log_prior(dt, problem.priors)
        t_end = time.perf_counter()
    dt.attrs.update(fit_attrs(problem, sampling.to_attrs(kept, how.mcmc), mode))
    parameters, diagnostics = diagnose(
        dt,
        problem.spec.parameter_names(),
        method,
        mode.converged,
        sensitivity and pointwise,
        mode_outcome=mode.outcome,
    )
    if group_constants:  # the pooled prefactor of each liquid and bed, e.g. C_grain[glass-90um]
        parameters.update(summarise(dt, group_constants))
    n_obs = sum(problem.counts[b] for b in problem.obs)
    diagnostics.add(model_checks(parameters, problem.priors, n_obs))
    if pointwise:
        misfits = misfit_checks(dt, problem.spec.observables)
        diagnostics.add(misfits)
        if record.likelihood == "lognormal" and any(f.kind is Kind.WILD_VALUE for f in misfits):
            diagnostics.add([what_student_changes(problem, parameters, misfits, seed)])
    said = json.loads(problem.ds.attrs.get("warnings", "[]"))  # when the campaign was read
    diagnostics.add(Finding(Kind.CAMPAIGN, text) for text in said)
    diagnostics.add(unused_errors(problem))
    runtime = {
        # setup + mode + sampling + postprocess = total; compile is the CPU time XLA spent
        # compiling, summed over the threads that compile side by side (so it can exceed
        # the wall time), tracing not included
        "total": t_end - t_start,
        "compile": compiled.seconds,
        "setup": t_setup - t_start,
        "mode": t_mode - t_setup,
        "sampling": t_sample - t_mode,  # warmup and draws, or the optimisation and draws
        "postprocess": t_end - t_sample,
    }
    # the programs this fit made: each one's compile CPU seconds and whether its export came
    # from the store (a second process neither traces nor, with JAX's cache, compiles)
    runtime["programs"] = {
        p.name: {"compile_cpu_s": p.compile_s, "from_store": p.loaded}
        for p in compiled_model.programs()
        if id(p) not in programs_before
    }
    ess = [p["ess_bulk"] for p in parameters.values() if math.isfinite(p["ess_bulk"])]
    if ess and runtime["sampling"] > 0:
        runtime["min_ess_bulk_per_s"] = min(ess) / runtime["sampling"]
    return FitResult(
        datatree=dt,
        spec=problem.spec,
        method=method,
        seed=seed,
        parameters=parameters,
        diagnostics=diagnostics,
        runtime=runtime,
        priors=problem.priors,
        extra=extra,
        problem=problem,
        mode=mode,
        transforms=compiled_model,
        sampler=sampler,
    )
