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
    out = {}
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
    q = [(1 - level) / 2, 0.5, (1 + level) / 2]
    table = {
        "liquid": ds.liquid.values.astype(str),
        "grain": ds.grain.values.astype(str),
        **{k: np.asarray(ds[k].values, dtype=float) for k in ("D", "E", "U", "h")},
    }
    with np.errstate(all="ignore"), _quiet():
        for name in (*sizes, "Estar") if jammed else sizes:
            y, c = draws[name], draws[f"{name}_curve"]
            low, med, high = column_quantiles(y, q)
            clow, cmed, chigh = column_quantiles(c, q)
            logs = np.log(y)
            table |= {
                f"{name}_median": med,
                f"{name}_low": low,
                f"{name}_high": high,
                f"{name}_log_mean": np.nanmean(logs, axis=0),
                f"{name}_log_sd": np.nanstd(logs, axis=0, ddof=1),
                f"{name}_curve_median": cmed,
                f"{name}_curve_low": clow,
                f"{name}_curve_high": chigh,
            }
        if jammed:
            table["p_above_Estar"] = p_above
    return pd.DataFrame(table)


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


def predict_fit(fit, impacts, level=0.94, *, draws=DRAWS, seed=0) -> Prediction:
    """The posterior predictive of every size ``fit`` models at new ``impacts``.

    See :meth:`crater_infer.FitResult.predict`.
    """
    level = check_level(level)
    ds = new_impacts(impacts, [fit])
    samples = sample_sizes(fit, ds, draws, prng_key(seed))
    sizes = tuple(n for n in ph.sizes() if n in samples)
    jammed = "Estar" in samples
    p_above = samples.pop("p_above") if jammed else None
    draw_ds = draws_dataset(ds, samples, np.full(samples[sizes[0]].shape[0], fit.spec.law))
    p_above = p_above.mean(axis=0) if p_above is not None else None
    summary = summarise_draws(ds, samples, sizes, level, jammed, p_above)
    notes = prediction_notes(fit, ds)
    return Prediction(draw_ds, summary, level, {fit.spec.law: 1.0}, sizes, notes)


def sample_sizes(fit, ds, draws, key) -> dict:
    """Draws (samples, impacts) of each size's measurement and curve, of E*'s, and the
    probability of being above E*, in SI units."""
    spec = fit.spec
    law = ph.get_law(spec.law)
    p, pick = posterior_constants(fit, draws)
    if spec.pool:
        p, key = _pooled(fit, p, pick, ds, key)
    sizes = tuple(n for n in ph.sizes() if n in spec.blocks) or ("Dc",)
    jammed = "A" in p and "phi_c" in p
    scales, key = _measurement_scales(fit, p, pick, ds, key)
    logs = law_curves(law, p, _impact(ds), sizes, jammed, spec.width)
    n = (pick.size, ds.sizes["impact"])
    out = {}
    for name in sizes:
        key, k = split(key, 2)
        curve = np.broadcast_to(logs[name], n)
        sigma = p.get(f"sigma_{name}")
        noise = 0.0 if sigma is None else sigma[:, None] * _noise(k, n, spec)
        noise = noise + scales.get(name, 0.0)
        out[name], out[f"{name}_curve"] = np.exp(curve + noise), np.exp(curve)
    if jammed:
        log_estar = np.where(logs["Estar_ok"], logs["Estar"], np.nan)
        log_e = np.log(np.asarray(ds.E.values, dtype=float))[None, :]
        sigma = p.get("sigma_Estar", np.zeros(pick.size))[:, None]
        key, k = split(key, 2)
        # a new measurement of E* (as transitions.csv holds them) scatters about the law's
        out["Estar"] = np.exp(log_estar + sigma * _noise(k, n, spec))
        out["Estar_curve"] = np.exp(log_estar)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (log_e - log_estar) / sigma
        out["p_above"] = np.where(np.isfinite(log_estar), ndtr(z), 1.0)
        marble = log_e < log_estar
        for name in (n for n in sizes if ph.OBSERVABLES[n].below_estar):
            # the residue is a marble's: none above E*
            out[name] = np.where(marble, out[name], np.nan)
            out[f"{name}_curve"] = np.where(marble, out[f"{name}_curve"], np.nan)
    return out


def draws_dataset(ds, samples, model) -> xr.Dataset:
    coords = {
        "liquid": ("impact", ds.liquid.values.astype(str)),
        "grain": ("impact", ds.grain.values.astype(str)),
        "model": ("sample", np.asarray(model, dtype=str)),
    }
    out = xr.Dataset(
        {k: (("sample", "impact"), np.asarray(v)) for k, v in samples.items()}, coords=coords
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
    if "Dg" in fit.spec.blocks and "A" not in fit.spec.parameter_names():
        notes.append(
            "the fit does not model E*: D_g is predicted at every impact, as if each were below E*"
        )
    return notes
