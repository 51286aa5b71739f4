"""The result of a fit: its DataTree, summary and diagnostics; saving and loading."""

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from .. import physics as ph
from ..base.atomic import write_result
from ..base.netcdf import to_netcdf
from ..base.numbers import number
from ..base.options import Model, Sampling
from ..errors import InputError
from ..models import ModelSpec
from .datatree import observations_fingerprint
from .diagnostics import diagnose, summarise
from .findings import Diagnostics
from .fit_file import check_attrs, check_draws, check_scales
from .mode import Mode, posterior_mode
from .problem import Problem, build_problem
from .samplers import METHODS
from .transforms import Transforms, model_transforms


def model_record(spec: ModelSpec, priors) -> Model:
    """The :class:`~crater_infer.base.options.Model` record of a model's spec and its
    resolved priors: what refits the same model."""
    return Model(
        law=spec.law,
        likelihood=spec.likelihood,
        pool=spec.pool_entries(),
        eiv=spec.eiv,
        observables=tuple(spec.observables),
        priors=priors,
    )


@dataclass(kw_only=True)
class FitResult:
    """A fit: the DataTree and everything the report needs (built by keyword)."""

    datatree: xr.DataTree
    spec: ModelSpec
    method: str
    seed: int
    parameters: dict
    diagnostics: Diagnostics
    runtime: dict
    priors: dict
    extra: dict = field(default_factory=dict)
    problem: "Problem | None" = field(default=None, repr=False)
    mode: "Mode | None" = field(default=None, repr=False)
    transforms: "Transforms | None" = field(default=None, repr=False)
    sampler: object = field(default=None, repr=False)  # the NUTS runner, reused by refits
    path: Path | None = None  # the NetCDF file it was loaded from, if any

    @property
    def observables(self) -> tuple[str, ...]:
        """What the fit's campaign measured, as its observation blocks (of ``Dc``, ``dc``,
        ``Dg``, ``morphology``, ``Estar``): a notebook draws the figures of these alone."""
        return tuple(self.spec.observables)

    @property
    def attrs(self) -> dict:
        """The fit's provenance: campaign, model, priors, seed, method, version."""
        return self.datatree.attrs

    @property
    def model(self) -> Model:
        """What the fit fitted (its :class:`~crater_infer.base.options.Model`: the law, its
        options, the observables and the priors it used; a loaded fit's from its file)."""
        return model_record(self.spec, self.priors)

    @property
    def sampling(self) -> Sampling:
        """How the fit drew (its :class:`~crater_infer.base.options.Sampling`, restored from
        its attributes: a loaded fit's too)."""
        return Sampling.from_attrs(self.attrs)

    def built(self) -> "tuple[Problem, Transforms, Mode]":
        """The model of the fit (its problem, transforms and mode), rebuilt where the fit
        was loaded from a file (:meth:`ensure_problem`)."""
        self.ensure_problem()
        if self.problem is None or self.transforms is None or self.mode is None:
            raise InputError("the fit's model could not be rebuilt")  # ensure_problem's job
        return self.problem, self.transforms, self.mode

    def ensure_problem(self) -> "FitResult":
        """Rebuild the model of a loaded fit from its campaign (for refits and evidence).

        The campaign is the one the file names; its observations must match the file's
        fingerprint. The mode search is repeated (it is deterministic).
        """
        if self.problem is not None:
            return self
        a = self.attrs
        where = f"{self.path}: " if self.path else ""
        campaign = a.get("campaign_path") or a.get("campaign_source")
        paths = campaign.split(os.pathsep) if campaign else []
        if not paths or not all(Path(p).exists() for p in paths):
            raise InputError(
                f"{where}the campaign this fit was made from ({campaign or 'not recorded'}) "
                "is not found; refits and evidence need it: refit with crater-infer fit"
            )
        problem = build_problem(paths, self.model)
        if observations_fingerprint(problem.real_obs) != a["observations_fingerprint"]:
            raise InputError(
                f"{where}the campaign at {campaign} no longer holds the observations this "
                "fit used (its fingerprint differs); refit with crater-infer fit"
            )
        compiled_model = model_transforms(problem)
        mode = posterior_mode(problem, compiled_model)
        how, sampler = METHODS[self.method], None
        if how.reuses_sampler:  # the fit's own record, from its file
            sampler = how.prepare(compiled_model, problem, self.sampling)
        self.problem, self.transforms, self.mode, self.sampler = (
            problem,
            compiled_model,
            mode,
            sampler,
        )
        return self

    def to_dict(self) -> dict:
        """The JSON object of ``crater-infer fit --json``."""
        return {
            "model": self.spec.law,
            "method": self.method,
            "seed": self.seed,
            "observables": list(self.spec.observables),
            "budget": {
                k: self.datatree.attrs[k]
                for k in ("chains", "draws", "warmup", "max_draws", "mcse_target")
                if k in self.datatree.attrs
            },
            "parameters": self.parameters,
            "diagnostics": self.diagnostics.to_dict(),
            "runtime_s": self.runtime,
            **self.extra,
        }

    def coverage(self, level: float = 0.94, group: str = "posterior_predictive") -> dict:
        """Fraction of each measured size (D_c, d_c, D_g, E*) inside its own equal-tailed
        ``level`` predictive interval: near ``level`` where the model's scatter is right,
        far below where the law misses the data, above where the scatter is overstated."""
        if not 0 < level < 1:
            raise InputError(f"level must be between 0 and 1, not {level}")
        out = {}
        for b in self.spec.observables:
            if b == "morphology":  # labels: see plots.morphology_check
                continue
            pred = np.asarray(self.datatree[group][b].values)
            pred = pred.reshape(-1, pred.shape[-1])
            lo, hi = np.quantile(pred, [(1 - level) / 2, (1 + level) / 2], axis=0)
            y = np.asarray(self.datatree["observed_data"][b].values)
            out[b] = float(np.mean((y >= lo) & (y <= hi)))
        return out

    def predict(self, impacts, level: float = 0.94, *, draws: int | None = None, seed: int = 0):
        """The posterior predictive of every size this fit models at new ``impacts``.

        ``impacts``: a campaign CSV or folder, or a Dataset from
        :func:`crater_infer.load_campaign` (liquid, grain, D and one of E, U, h per row;
        measured columns are ignored). For each posterior draw (at most ``draws``) the
        laws give the noiseless curve (D_c, d_c = alpha D_c, D_g where the impact is
        below that draw's E*, E*) and the likelihood's scatter a new measurement.
        Returns a :class:`crater_infer.Prediction`: the draws (xarray), and per impact the
        median, the equal-tailed ``level`` interval, the mean and sd of the log of a new
        measurement (of the mixture of the draws' scatter laws), the curve's median and
        interval, and ``p_above_Estar``. ``draws=None`` takes as many draws as bring the
        interval's endpoints within 1% of its width in Monte Carlo error (said in the notes).
        """
        from .prediction import predict_fit

        return predict_fit(self, impacts, level, draws=draws, seed=seed)

    def save(self, path, force=False, inputs=()) -> Path:
        """Write the DataTree to NetCDF atomically; never replace a file without ``force``
        (nor, with it, anything crater-infer did not write); kept elsewhere if the write
        fails (:func:`crater_infer.base.atomic.write_result`)."""
        return write_result(
            path, lambda tmp: to_netcdf(self.datatree, tmp), force=force, inputs=inputs, kind="fit"
        )

    def table(self) -> str:
        """A readable summary table."""
        took = f"{self.runtime['total']:.1f} s" if "total" in self.runtime else f"{self.path}"
        w = max(12, 1 + max(map(len, self.parameters), default=0))
        lines = [
            f"{self.spec.law} fit by {self.method} on {', '.join(self.spec.observables)} ({took})",
            f"{'parameter':<{w}}{'mean':>11}{'sd':>11}{'eti 3%':>11}{'eti 97%':>11}"
            f"{'r_hat':>7}{'ess':>7}{'mcse':>10}",
        ]
        for name, s in self.parameters.items():
            lines.append(
                f"{name:<{w}}{s['mean']:>11.4g}{s['sd']:>11.3g}{s['eti_low']:>11.4g}"
                f"{s['eti_high']:>11.4g}{_num(s['r_hat'], '.3f'):>7}"
                f"{_num(s['ess_bulk'], '.0f'):>7}{s['mcse_mean']:>10.2g}"
            )
        d = self.diagnostics
        lines.append(
            f"divergences {d.divergences}, max r_hat {_num(d.max_r_hat, '.3f')}, "
            f"min ess_bulk {_num(d.min_ess_bulk, '.0f')}"
        )
        lines += [f"WARNING: {w}" for w in d.findings] or ["diagnostics: all clear"]
        return "\n".join(lines)


def _num(x, fmt):
    return number(x, fmt, missing="nan")


def load_fit(path) -> FitResult:
    """Read a fit saved by :meth:`FitResult.save` (``crater-infer fit --out``).

    The result holds the DataTree (``.datatree``), its summary and diagnostics; what
    needs the model (refits, evidence) rebuilds it from the campaign the file names.
    """
    path = Path(path)
    if not path.is_file():
        if not os.path.lexists(path):
            what = "no such fit file"
        elif path.is_dir():
            what = "a folder, not a fit file"
        elif path.is_symlink() and not path.exists():
            what = "a link to nothing"
        else:  # a fifo, a device (a link to /dev/zero), a socket: never read
            what = "not a regular file (a fifo, a device or a socket)"
        raise InputError(f"{path}: {what}; give a NetCDF file from crater-infer fit --out")
    try:
        dt = xr.open_datatree(path)
        dt.load()
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a fit saved by crater-infer fit --out ({err})") from None
    a = dt.attrs
    if "observations_fingerprint" not in a or "model" not in a:
        raise InputError(f"{path}: not a fit saved by crater-infer fit --out (no provenance)")
    priors = check_attrs(a, path)
    check_draws(dt, priors, path)
    observables = tuple(b for b in a["observables"].split(",") if b)
    pool = tuple(p for p in a.get("pool", "").split(",") if p)
    spec = ModelSpec.unchecked(
        a["model"],
        observables,
        a.get("likelihood", "lognormal"),
        pool,
        bool(a.get("eiv", 0)),
        scales=check_scales(a, path),
    )
    parameters, diagnostics = diagnose(
        dt,
        list(priors),
        a["method"],
        bool(a.get("mode_converged", 1)),
        mode_outcome=str(a.get("mode_outcome", "")),
    )
    pre = ph.get_law(spec.law).prefactor if spec.law in ph.LAWS else None
    levels = [f"{pre}_{g}" for g in spec.pool] + [f"scale_{k}" for k, _, _ in spec.scale_pools()]
    levels = [n for n in levels if n in dt.posterior.data_vars]
    if levels:  # each group's constant and scale, as the fit had them
        parameters.update(summarise(dt, levels))
    return FitResult(
        datatree=dt,
        spec=spec,
        method=a["method"],
        seed=int(a["seed"]),
        parameters=parameters,
        diagnostics=diagnostics,
        runtime={},
        priors=priors,
        path=path,
    )
