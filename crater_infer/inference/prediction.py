"""Posterior prediction of new impacts: every observable a fit models, with its uncertainty.

For each posterior draw of the constants the laws give the noiseless value at the new
impact (the "curve": D_c from the law, d_c = alpha D_c, D_g from the residue law, E* from
the jamming criterion); the likelihood's scatter added to it gives a new measurement.
The predictive of a new measurement holds both the constants' uncertainty and the
scatter; the curve's holds the first alone. Both are given, labelled.
"""

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import xarray as xr
from scipy.special import ndtr

from .. import physics as ph
from ..errors import InputError
from .curves import law_curves
from .keys import generator, prng_key, split

SHAPES = ph.SIZES  # the shipped positive sizes a fit predicts (ph.sizes(): every one)
DRAWS = 4000  # posterior draws a prediction uses at most (evenly spaced over the chains)
PRECISION = 0.01  # the Monte Carlo error an interval's endpoint may carry, of its width
PILOT = 250  # posterior draws of the pilot that sizes a prediction's draws
PILOT_IMPACTS = 2000  # the first impacts of a plan the pilot predicts
STATS = ("median", "low", "high", "log_mean", "log_sd", "curve_median", "curve_low", "curve_high")
"""The summary of each size: the predictive of a new measurement (median, the interval
at ``level``, the mean and sd of its natural log) and of the noiseless curve."""


@dataclass
class Prediction:
    """Predictions at new impacts: draws, their summary and what they came from.

    ``draws``: an xarray Dataset on (``sample``, ``impact``) in SI units: each size's new
    measurement (``Dc``, ...) and noiseless curve (``Dc_curve``, ...), where the fit
    models it ``Estar`` (a new measurement of the transition energy, with the scatter
    ``sigma_Estar``) and ``Estar_curve`` (the law's), and the law each sample came from
    (``model``). ``summary``: one row per impact, ``<name>_<stat>`` for each size and for
    ``Estar`` (:data:`STATS`, SI units) and ``p_above_Estar``. ``weights``: each law's share of the
    samples (1 for a single fit).
    """

    draws: xr.Dataset | None  # None: a long plan predicted a chunk at a time, draws not kept
    summary: pd.DataFrame
    level: float
    weights: dict
    sizes: tuple
    notes: list = field(default_factory=list)

    def to_dict(self, units=None) -> dict:
        """The JSON object of ``crater-infer predict --fit ... --json``: per impact its
        conditions and every summary value, sizes in ``units`` (name -> unit, default m)."""
        from ..campaign.units import unit_factor

        rows = []
        for _, r in self.summary.iterrows():
            row = {k: _plain(r[k]) for k in ("liquid", "grain", "D", "E", "U", "h")}
            for name in self.sizes:
                unit = (units or {}).get(name, "m")
                f = unit_factor(unit, "length", name)
                row[name] = {"unit": unit, **{s: _plain(_in(r, name, s, f)) for s in STATS}}
            if "p_above_Estar" in r:
                row["p_above_Estar"] = _plain(r["p_above_Estar"])
            if "Estar_median" in r:
                row["Estar"] = {"unit": "J", **{s: _plain(r[f"Estar_{s}"]) for s in STATS}}
            rows.append(row)
        return {
            "level": self.level,
            "weights": self.weights,
            "interval": "equal-tailed",
            "impacts": rows,
            "notes": self.notes,
        }


def _in(row, name, stat, factor):
    """A summary value in the unit of SI ``factor``: the log mean of the value in that unit,
    the log sd as it is, every other value divided."""
    value = row[f"{name}_{stat}"]
    if stat == "log_mean":
        return value - math.log(factor)
    return value if stat == "log_sd" else value / factor


def _plain(v):
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def check_level(level) -> float:
    if not (isinstance(level, (int, float)) and 0 < level < 1):
        raise InputError(f"level must be a probability between 0 and 1 (got {level!r})")
    return float(level)


def new_impacts(impacts, fits=()) -> xr.Dataset:
    """New impacts as a campaign Dataset: a Dataset as :func:`load_campaign` gives, or a
    campaign CSV or folder (measured columns, if any, are ignored), whose liquids and beds
    may be any that the ``fits``' campaigns defined, beside the registry and the plan's
    own ``materials.csv``."""
    if isinstance(impacts, xr.Dataset):
        return impacts
    from ..campaign import load_campaign
    from .fit_file import fit_materials

    return load_campaign(impacts, fit_materials(fits))


def impacts_at(liquid, grain, D, E) -> xr.Dataset:
    """New impacts of one liquid and bed (objects with their properties, as
    :func:`crater_infer.get_liquid` gives) at drop sizes ``D`` [m] and energies ``E`` [J]
    (broadcast together), as a campaign Dataset."""
    D, E = np.broadcast_arrays(np.asarray(D, dtype=float), np.asarray(E, dtype=float))
    D, E = D.ravel(), E.ravel()
    U = np.asarray(ph.velocity_from_energy(E, D, liquid.rho))
    h = np.asarray(ph.height_from_velocity(U, D, liquid.rho))
    values = {"D": D, "E": E, "U": U, "h": np.where(np.isfinite(h), h, np.nan)}
    for k in ("rho", "sigma", "eta"):
        values[k] = np.full(D.size, float(getattr(liquid, k)))
    for k in ("d_grain", "rho_grain", "phi"):
        values[k] = np.full(D.size, float(getattr(grain, k)))
    coords = {
        "liquid": ("impact", [liquid.name] * D.size),
        "grain": ("impact", [grain.name] * D.size),
    }
    return xr.Dataset({k: ("impact", v) for k, v in values.items()}, coords=coords)


def _impact(ds) -> ph.Impact:
    return ph.Impact(*(np.asarray(ds[k].values, dtype=float) for k in ph.impact.FIELDS))


def posterior_constants(fit, draws=DRAWS) -> tuple[dict, np.ndarray]:
    """Every global constant of ``fit``'s model: (name -> (samples,), the flat draw indices),
    at most ``draws`` samples evenly spaced over the chains; a constant the prior fixes
    repeats its value."""
    post = fit.datatree["posterior"]
    total = post.sizes["chain"] * post.sizes["draw"]
    pick = np.unique(np.linspace(0, total - 1, min(draws, total)).round().astype(int))
    out = {}
    for name in fit.spec.parameter_names():
        if name in post:
            out[name] = np.asarray(post[name].values, dtype=float).reshape(total)[pick]
        elif fit.priors.get(name, {}).get("dist") == "fixed":
            out[name] = np.full(pick.size, float(fit.priors[name]["value"]))
        else:
            raise InputError(f"the fit of {fit.spec.law} has no posterior draws of {name}")
    return out, pick


def _pooled(fit, p, pick, ds, key):
    """The prefactor at each (sample, impact) where the fit pools it: the fitted group
    offset for a liquid or bed the campaign had, a fresh draw from the population for
    one it had not."""
    law = ph.get_law(fit.spec.law)
    log_offset = np.zeros((pick.size, ds.sizes["impact"]))
    for kind in fit.spec.pool:
        zi, key = _group_offsets(fit, f"z_{kind}", kind, pick, ds, key)
        log_offset += p[f"tau_{kind}"][:, None] * zi
    p = dict(p)
    p[law.prefactor] = p[law.prefactor][:, None] * np.exp(log_offset)
    return p, key


def _group_offsets(fit, name, label, pick, ds, key):
    """The standard-normal offsets ``name`` (samples, impacts) of each new impact's
    ``label``: the fitted group's where the campaign had it, a fresh draw from the
    population for a group it had not (or an impact without the label); and the key left."""
    post = fit.datatree["posterior"]
    z = np.asarray(post[name].values, dtype=float)
    z = z.reshape(-1, z.shape[-1])[pick]
    known = [str(v) for v in post[label].values]
    key, k = split(key, 2)
    fresh = generator(k).standard_normal((pick.size, ds.sizes["impact"]))
    names = ds[label].values.astype(str) if label in ds.coords else [None] * ds.sizes["impact"]
    zi = np.stack(
        [z[:, known.index(n)] if n in known else fresh[:, i] for i, n in enumerate(names)],
        axis=1,
    )
    return zi, key


def _measurement_scales(fit, p, pick, ds, key):
    """The log of each observable's measurement scale (samples, impacts) where the fit
    pools one by a label (``scale_Dc_session``): what a new measurement by that group
    carries, not the law's own curve; and the key left."""
    out: dict = {}
    for k, label, names in fit.spec.scale_pools():
        zi, key = _group_offsets(fit, f"z_scale_{k}", label, pick, ds, key)
        for name in names:
            out[name] = out.get(name, 0.0) + p[f"tau_scale_{k}"][:, None] * zi
    return out, key


def _noise(key, shape, spec):
    if spec.likelihood == "student":
        return generator(key).standard_t(spec.nu, shape)
    return generator(key).standard_normal(shape)


def summarise_draws(ds, draws, sizes, level, jammed, p_above) -> pd.DataFrame:
    """Each impact's summary (:data:`STATS` of each size, and of E* where modelled).

    The predictive of a new measurement is the mixture of the draws' own distributions
    (each draw's curve with its fitted scatter, log-normal or Student's t): its quantiles
    solve the mixture's CDF, and its log mean and sd are the mixture's, so that no noise
    drawn adds Monte Carlo error. The frame's ``attrs["interval_error"]`` is the largest
    Monte Carlo error of an interval's endpoint, as a fraction of the interval's width
    (:func:`mixture_quantiles`). The law's curve is summarised by its draws' quantiles."""
    q = [(1 - level) / 2, 0.5, (1 + level) / 2]
    table = {
        "liquid": ds.liquid.values.astype(str),
        "grain": ds.grain.values.astype(str),
        **{k: np.asarray(ds[k].values, dtype=float) for k in ("D", "E", "U", "h")},
    }
    error = 0.0
    with np.errstate(all="ignore"), _quiet():
        for name in (*sizes, "Estar") if jammed else sizes:
            y, c = draws[name], draws[f"{name}_curve"]
            clow, cmed, chigh = column_quantiles(c, q)
            if f"loc:{name}" in draws:
                loc, sigma, nu = (draws[f"{k}:{name}"] for k in ("loc", "sigma", "nu"))
                log_mean, log_sd = mixture_moments(loc, sigma, nu)
                from scipy.special import ndtri

                start = [log_mean + log_sd * ndtri(p) for p in q]  # a normal's: near
                (low, med, high), err = mixture_quantiles(loc, sigma, nu, q, start)
                error = max(error, err)
            else:  # no scatter: a new measurement is the curve
                low, med, high = column_quantiles(y, q)
                logs = np.log(y)
                log_mean, log_sd = np.nanmean(logs, axis=0), np.nanstd(logs, axis=0, ddof=1)
            table |= {
                f"{name}_median": med,
                f"{name}_low": low,
                f"{name}_high": high,
                f"{name}_log_mean": log_mean,
                f"{name}_log_sd": log_sd,
                f"{name}_curve_median": cmed,
                f"{name}_curve_low": clow,
                f"{name}_curve_high": chigh,
            }
        if jammed:
            table["p_above_Estar"] = p_above
    out = pd.DataFrame(table)
    out.attrs["interval_error"] = error
    return out


def _cdf_pdf(z, nu):
    """The standard law's CDF and density at ``z``: normal where ``nu`` is infinite, else
    Student's t with ``nu`` degrees of freedom (``nu`` broadcast against ``z``)."""
    student = np.isfinite(nu)
    if not student.any():
        return ndtr(z), np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    from scipy.special import gammaln, stdtr

    v = np.where(student, nu, 1.0)
    norm = np.exp(gammaln((v + 1) / 2) - gammaln(v / 2)) / np.sqrt(v * math.pi)
    t_cdf, t_pdf = stdtr(v, z), norm * (1 + z * z / v) ** (-(v + 1) / 2)
    if student.all():
        return t_cdf, t_pdf
    return (
        np.where(student, t_cdf, ndtr(z)),
        np.where(student, t_pdf, np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)),
    )


def _ppf(q, nu):
    """The standard law's ``q`` quantile, by ``nu`` as :func:`_cdf_pdf`."""
    from scipy.special import ndtri, stdtrit

    return np.where(np.isfinite(nu), stdtrit(np.where(np.isfinite(nu), nu, 1.0), q), ndtri(q))


def mixture_quantiles(loc, sigma, nu, q, start=None, tol=1e-7):
    """The ``q`` quantiles (natural units) at each impact of the equal mixture of the draws'
    log-scale laws ``loc + sigma * T_nu`` (``loc`` (draws, impacts), NaN where a draw has
    none; ``sigma``, ``nu`` (draws, 1)), and the largest Monte Carlo error of the first and
    last quantile as a fraction of the distance between them, over the impacts where at
    least half the draws have one (a residue near E* is the few draws' below it: its
    precision is theirs, whatever the draws).

    Each quantile t solves mean_s G((t - loc_s) / sigma_s) = q (to ``tol`` in probability:
    about a millionth of the scatter in t) by Newton's method inside a
    bracket that always holds it (the draws' own quantiles, least and greatest), from
    ``start`` (log quantiles, e.g. of sampled measurements) where given; an impact leaves
    the iteration once solved. Its Monte Carlo error is the sd of that mean over the draws
    (taken as independent: they are spread evenly over the chains) divided by the
    mixture's density at t."""
    loc = np.asarray(loc, dtype=float)
    valid = np.isfinite(loc)
    count = valid.sum(axis=0)
    cols = np.flatnonzero(count)
    out = np.full((len(q), loc.shape[1]), np.nan)
    if cols.size == 0:
        return out, 0.0
    loc, valid, count = loc[:, cols], valid[:, cols], count[cols]
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float).reshape(-1, 1), (loc.shape[0], 1))
    nu = np.broadcast_to(np.asarray(nu, dtype=float).reshape(-1, 1), (loc.shape[0], 1))
    scale = 1.0 / sigma
    # a draw without one sits at +inf: its CDF and density there are 0, it adds nothing
    centre = np.where(valid, loc, np.inf) * scale
    errors = []
    for i, qi in enumerate(q):
        own = np.where(valid, loc + sigma * _ppf(qi, nu), np.nan)
        lo, hi = np.nanmin(own, axis=0), np.nanmax(own, axis=0)
        t = np.nanmean(own, axis=0) if start is None else np.asarray(start[i])[cols]
        t = np.where(np.isfinite(t) & (t > lo) & (t < hi), t, 0.5 * (lo + hi))
        if not np.isfinite(nu).any():  # log-normal: the sums in one compiled pass
            spread, density = _solve_normal(t, lo, hi, centre, scale, count, qi, tol)
        else:
            spread, density = _solve(t, lo, hi, centre, scale, nu, valid, count, qi, tol)
        with np.errstate(divide="ignore", invalid="ignore"):
            errors.append(np.exp(t) * spread / density)
        out[i, cols] = np.exp(t)
    width = out[-1, cols] - out[0, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        worst = np.maximum(errors[0], errors[-1]) / width
    worst = worst[np.isfinite(worst) & (count >= 0.5 * valid.shape[0])]
    return out, float(worst.max()) if worst.size else 0.0


def _solve(t, lo, hi, centre, scale, nu, valid, count, q, tol):
    """Newton's method in the bracket [lo, hi] for mean_s G(t scale_s - centre_s) = q,
    ``t`` solved in place, each impact leaving once solved; (the sd of the mean of the
    draws' CDFs at the solution, the mixture's density there)."""
    act = np.arange(t.size)
    spread, density = np.empty(t.size), np.empty(t.size)
    for _ in range(100):
        ta, la, ha, n = t[act], lo[act], hi[act], count[act]
        cdf, pdf = _cdf_pdf(ta * scale - centre[:, act], nu)
        mean = cdf.sum(axis=0) / n
        gap = mean - q
        dens = (pdf * scale).sum(axis=0) / n
        la, ha = np.where(gap < 0, ta, la), np.where(gap > 0, ta, ha)
        lo[act], hi[act] = la, ha
        done = (np.abs(gap) < tol) | (ha - la < tol * (1 + np.abs(ta)))
        if done.any():
            d = np.flatnonzero(done)
            dev = np.where(valid[:, act[d]], cdf[:, d] - mean[d], 0.0)
            spread[act[d]] = np.sqrt((dev**2).sum(axis=0)) / n[d]
            density[act[d]] = dens[d]
        t[act] = np.where(done, ta, _step(ta, gap, dens, la, ha))
        act = act[~done]
        if act.size == 0:
            break
    return spread, density


def _step(t, gap, density, lo, hi):
    """Newton's step, or the bracket's midpoint where the step leaves it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        step = t - gap / density
    return np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))


_NORMAL_SUMS: list = []


def _normal_sums(t, centre, scale):
    """(sum of the CDFs, of the densities, of the CDFs squared) over the draws, at each
    impact, of the standard normal at ``t scale - centre``: one fused pass (XLA), compiled
    once per shape."""
    if not _NORMAL_SUMS:
        import jax
        import jax.numpy as jnp

        def sums(t, centre, scale):
            z = t[None, :] * scale - centre
            cdf = jax.scipy.special.ndtr(z)
            pdf = jnp.exp(-0.5 * z * z) * (scale / math.sqrt(2 * math.pi))
            return cdf.sum(0), pdf.sum(0), (cdf * cdf).sum(0)

        _NORMAL_SUMS.append(jax.jit(sums))
    return (np.asarray(v) for v in _NORMAL_SUMS[0](t, centre, scale))


def _solve_normal(t, lo, hi, centre, scale, count, q, tol):
    """:func:`_solve` for the log-normal, every impact in every pass (one shape: one
    compiled program), the draws' CDFs summed in XLA."""
    import jax

    centre = jax.device_put(centre)  # once: every pass reads it
    done = np.zeros(t.size, bool)
    for _ in range(100):
        total, dens, squares = _normal_sums(t, centre, scale)
        mean, dens = total / count, dens / count
        gap = mean - q
        lo, hi = np.where(gap < 0, t, lo), np.where(gap > 0, t, hi)
        done |= (np.abs(gap) < tol) | (hi - lo < tol * (1 + np.abs(t)))
        if done.all():
            break
        t[:] = np.where(done, t, _step(t, gap, dens, lo, hi))
    spread = np.sqrt(np.maximum(squares / count - mean**2, 0.0) / count)
    return spread, dens


def mixture_moments(loc, sigma, nu):
    """The mean and sd of the log of a new measurement under the mixture (the sd of Student's
    t is sigma * sqrt(nu / (nu - 2)), infinite for nu <= 2)."""
    loc = np.asarray(loc, dtype=float)
    valid = np.isfinite(loc)
    count = valid.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(valid, loc, 0.0).sum(axis=0) / count
        factor = np.where(np.isfinite(nu), nu / (nu - 2), 1.0)
        factor = np.where(np.isfinite(nu) & (nu <= 2), np.inf, factor)
        inner = np.where(valid, np.broadcast_to(sigma**2 * factor, loc.shape), 0.0)
        outer = np.where(valid, (loc - mean) ** 2, 0.0)
        var = (inner + outer).sum(axis=0) / count
    return np.where(count > 0, mean, np.nan), np.where(count > 0, np.sqrt(var), np.nan)


def column_quantiles(a, q) -> np.ndarray:
    """``np.nanquantile(a, q, axis=0)`` (its linear interpolation, the same numbers to the
    bit) for every column at once: NumPy's loops over the columns in Python wherever one
    holds a NaN (a residue above E* in some draws), 14 s of a 10,000-impact plan."""
    a = np.asarray(a, dtype=float)
    nan = np.isnan(a)
    if not nan.any():
        return np.quantile(a, q, axis=0)
    ordered = np.sort(a, axis=0)  # NaNs last
    cols = np.flatnonzero((~nan).any(axis=0))
    n = (~nan[:, cols]).sum(axis=0)
    out = np.full((len(q), a.shape[1]), np.nan)
    for i, qi in enumerate(q):
        virtual = (n - 1) * qi
        below = np.floor(virtual)
        gamma = virtual - below
        lo = ordered[below.astype(int), cols]
        hi = ordered[np.minimum(below.astype(int) + 1, n - 1), cols]
        diff = hi - lo
        value = lo + diff * gamma  # NumPy's lerp, from the nearer end
        np.subtract(hi, diff * (1 - gamma), out=value, where=gamma >= 0.5)
        out[i, cols] = value
    return out


class _quiet:
    """Silence NumPy's warning for an all-NaN column (D_g above E* in every draw)."""

    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def held_draws(fit) -> int:
    """The posterior draws a fit holds (chains x draws)."""
    post = fit.datatree["posterior"]
    return int(post.sizes["chain"] * post.sizes["draw"])


def sized_draws(error, held, pilot=PILOT) -> int:
    """The posterior draws that bring an interval's Monte Carlo error, ``error`` (a fraction
    of its width) at ``pilot`` draws, under :data:`PRECISION`: the error falls as one over
    the square root of the draws; at least ``pilot``, at most the ``held`` draws."""
    need = math.ceil(pilot * (error / PRECISION) ** 2 * 1.2) if error > 0 else pilot
    return int(min(max(need, pilot), held))


def precision_note(error, draws, level) -> str:
    """What the notes say of the intervals' Monte Carlo error."""
    said = (
        f"{draws:,} posterior draws: the {100 * level:g}% intervals' endpoints carry a Monte "
        f"Carlo error of at most {100 * error:.2g}% of their width"
    )
    if error > PRECISION:
        said += f" (more than {100 * PRECISION:g}%: the fits hold too few draws for that)"
    return said


def predict_fit(fit, impacts, level=0.94, *, draws=None, seed=0) -> Prediction:
    """The posterior predictive of every size ``fit`` models at new ``impacts``.

    See :meth:`crater_infer.FitResult.predict`.
    """
    level = check_level(level)
    ds = new_impacts(impacts, [fit])
    if draws is None:  # a pilot gives the draws the intervals' precision needs
        first = ds.isel(impact=slice(0, PILOT_IMPACTS))
        pilot = sample_sizes(fit, first, PILOT, prng_key(seed))
        sizes = tuple(n for n in ph.sizes() if n in pilot)
        jammed = "Estar" in pilot
        pilot.pop("p_above", None)
        error = summarise_draws(first, pilot, sizes, level, jammed, None).attrs["interval_error"]
        draws = sized_draws(error, held_draws(fit))
    samples = sample_sizes(fit, ds, draws, prng_key(seed))
    sizes = tuple(n for n in ph.sizes() if n in samples)
    jammed = "Estar" in samples
    p_above = samples.pop("p_above") if jammed else None
    draw_ds = draws_dataset(ds, samples, np.full(samples[sizes[0]].shape[0], fit.spec.law))
    p_above = p_above.mean(axis=0) if p_above is not None else None
    summary = summarise_draws(ds, samples, sizes, level, jammed, p_above)
    notes = prediction_notes(fit, ds)
    n = samples[sizes[0]].shape[0]
    notes.append(precision_note(summary.attrs["interval_error"], n, level))
    return Prediction(draw_ds, summary, level, {fit.spec.law: 1.0}, sizes, notes)


def sample_sizes(fit, ds, draws, key) -> dict:
    """Draws (samples, impacts) of each size's measurement and curve, of E*'s, and the
    probability of being above E*, in SI units."""
    spec = fit.spec
    law = ph.get_law(spec.law)
    p, pick = posterior_constants(fit, draws)
    if spec.pool:
        p, key = _pooled(fit, p, pick, ds, key)
    sizes = tuple(n for n in ph.sizes() if n in spec.observables) or ("Dc",)
    jammed = "A" in p and "phi_c" in p
    scales, key = _measurement_scales(fit, p, pick, ds, key)
    logs = law_curves(law, p, _impact(ds), sizes, jammed, spec.width)
    n = (pick.size, ds.sizes["impact"])
    out = {}
    nu = np.full((pick.size, 1), spec.nu if spec.likelihood == "student" else np.inf)
    for name in sizes:
        key, k = split(key, 2)
        curve = np.broadcast_to(logs[name], n)
        sigma = p.get(f"sigma_{name}")
        noise = 0.0 if sigma is None else sigma[:, None] * _noise(k, n, spec)
        loc = curve + scales.get(name, 0.0)
        out[name], out[f"{name}_curve"] = np.exp(loc + noise), np.exp(curve)
        if sigma is not None:  # each draw's distribution of a new measurement (its log)
            out[f"loc:{name}"], out[f"sigma:{name}"] = loc, sigma[:, None]
            out[f"nu:{name}"] = nu
    if jammed:
        log_estar = np.where(logs["Estar_ok"], logs["Estar"], np.nan)
        log_e = np.log(np.asarray(ds.E.values, dtype=float))[None, :]
        sigma = p.get("sigma_Estar", np.zeros(pick.size))[:, None]
        key, k = split(key, 2)
        # a new measurement of E* (as transitions.csv holds them) scatters about the law's
        out["Estar"] = np.exp(log_estar + sigma * _noise(k, n, spec))
        out["Estar_curve"] = np.exp(log_estar)
        if "sigma_Estar" in p:
            out["loc:Estar"], out["sigma:Estar"], out["nu:Estar"] = log_estar, sigma, nu
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (log_e - log_estar) / sigma
        out["p_above"] = np.where(np.isfinite(log_estar), ndtr(z), 1.0)
        marble = log_e < log_estar
        for name in (n for n in sizes if ph.OBSERVABLES[n].below_estar):
            # the residue is a marble's: none above E*
            out[name] = np.where(marble, out[name], np.nan)
            out[f"{name}_curve"] = np.where(marble, out[f"{name}_curve"], np.nan)
            if f"loc:{name}" in out:
                out[f"loc:{name}"] = np.where(marble, out[f"loc:{name}"], np.nan)
    return out


def draws_dataset(ds, samples, model) -> xr.Dataset:
    coords = {
        "liquid": ("impact", ds.liquid.values.astype(str)),
        "grain": ("impact", ds.grain.values.astype(str)),
        "model": ("sample", np.asarray(model, dtype=str)),
    }
    out = xr.Dataset(
        {k: (("sample", "impact"), np.asarray(v)) for k, v in samples.items() if ":" not in k},
        coords=coords,
    )
    for k in ("D", "E", "U", "h"):
        out[k] = ("impact", np.asarray(ds[k].values, dtype=float))
    for k in map(str, out.data_vars):
        o = ph.OBSERVABLES.get(k.removesuffix("_curve"))
        si = o.si_unit if o is not None else None
        out[k].attrs["units"] = si or (
            "J" if k in ("E", "Estar", "Estar_curve") else "m/s" if k == "U" else "m"
        )
        if k.endswith("_curve"):
            out[k].attrs["meaning"] = "the law's noiseless value (the constants' uncertainty)"
        elif k in ph.sizes() or k == "Estar":
            out[k].attrs["meaning"] = "a new measurement (the constants' uncertainty and scatter)"
    return out


def prediction_notes(fit, ds) -> list:
    notes = []
    measured = [n for n in ph.measured_columns() if n in ds]
    if measured or ("Estar" in ds and ds.sizes.get("transition", 0)):
        notes.append(
            f"the impacts' measured columns ({', '.join(measured) or 'transitions'}) are "
            "ignored: a prediction uses their conditions only"
        )
    for kind in fit.spec.pool:
        if kind not in ds.coords:
            notes.append(
                f"the new impacts name no {kind}: the prefactor of each is a new {kind}'s, "
                f"drawn from the fitted spread of {kind}s (tau_{kind})"
            )
    for k, label, names in fit.spec.scale_pools():
        if label not in ds.coords:
            notes.append(
                f"the new impacts name no {label}: the scale of each new measurement of "
                f"{', '.join(names)} is a new {label}'s, drawn from the fitted spread "
                f"(tau_scale_{k})"
            )
    if "Dg" in fit.spec.observables and "A" not in fit.spec.parameter_names():
        notes.append(
            "the fit does not model E*: D_g is predicted at every impact, as if each were below E*"
        )
    return notes
