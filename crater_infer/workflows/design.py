"""Design the next campaign: the impacts that would tell laws apart, or pin a constant down.

Candidates are the lab's controllable inputs (liquid, bed, drop size, release height) on
a grid inside the ranges given. Each is scored by the expected gain of measuring its crater
diameter, under the current posteriors of the models fitted to the campaign (the laws
differ in D_c; depths, residues and E* follow from it):

- ``discriminate``: the expected log Bayes factor in favour of the true model, E =
  sum_m p(m) E_{y ~ p(y | m)} [log p(y | m) - log sum_{m' != m} q(m') p(y | m')], in nats,
  with p(m) the models' current predictive (pseudo-BMA) weights and q the others' weights
  among themselves: 0 where every law predicts the same, growing with every impact that
  tells them apart (unlike the mutual information, which stops at the entropy of p(m) once
  one impact decides);
- ``constrain PARAM``: the expected reduction of PARAM's posterior sd (one of the law's
  constants, which D_c impacts inform).

Both are Monte Carlo estimates, their standard errors reported beside each score. For
``discriminate``, outcomes y are simulated from one half of each model's posterior draws and
scored with the other half (predictive densities as averages over draws); the error is
over the simulated outcomes. For ``constrain``, the posterior draws' covariance is updated
by the impacts (linearised about the draws: exact for a log-linear law with a Gaussian
posterior); the error is over bootstrap resamples of the draws.

A batch is chosen greedily: each impact is the one that adds most to the joint score of
those already chosen (the same simulated outcomes and posterior draws throughout, so
impacts that tell the same thing add less together than apart), and each candidate of the
grid is planned at most once: a plan is not ``budget`` copies of the best impact.
"""

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import physics as ph
from .. import plots
from ..base.options import Model, sampling_of
from ..campaign.materials import merge_materials
from ..errors import InputError
from ..inference.fit_file import fit_materials

GOALS = ("discriminate", "constrain")
DRAWS = 400  # posterior draws per model (half simulate outcomes, half score them)
OUTCOMES = 128  # simulated outcomes per model and candidate
N_D, N_H = 6, 12  # grid of drop sizes and release heights per material pair
D_RANGE = (1.5e-3, 5.0e-3)  # [m] drops a lab makes with a syringe
H_RANGE = (0.01, 3.0)  # [m] release heights


@dataclass
class Plan:
    """A plan of impacts (:func:`plan`) and the scores behind it."""

    goal: str
    models: list
    weights: dict
    param: str | None
    impacts: Any  # DataFrame: liquid, grain, D, h, E, gain (cumulative), gain_err, step gain
    candidates: Any  # DataFrame: every candidate's single-impact score and its error
    notes: list = field(default_factory=list)


def check_ranges(D_range, h_range) -> None:
    """Refuse ranges (metres) that are not increasing, implausible (a unit slip, by the
    campaign reader's own check) or hold drops that break up in free fall."""
    from ..campaign.load import TABLE_D_MAX
    from ..campaign.schema import implausible

    for name, (lo, hi) in (("D", D_range), ("h", h_range)):
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise InputError(f"--{name}: the range must be positive and increasing (got {lo}:{hi})")
        for end in (lo, hi):
            reason = implausible(name, end)
            if reason:
                raise InputError(
                    f"--{name}: {end:g} m is {reason}; write the range with units, "
                    f"e.g. {'1.5mm:5mm' if name == 'D' else '1cm:3m'}"
                )
    if D_range[1] > TABLE_D_MAX:
        raise InputError(
            f"--D: drops up to {D_range[1] * 1e3:g} mm; drops larger than {TABLE_D_MAX * 1e3:g} mm "
            "break up in free fall (past the terminal-velocity table): plan at most 5.8mm"
        )


def lab_materials(known, liquids, grains) -> tuple[list, list]:
    """The liquids and beds (records) a plan may use, each looked up among ``known`` (a
    campaign's or fit's own, ``{"liquid": ..., "grain": ...}``) and the registry: an
    unknown name is refused here, before any fitting."""
    from ..campaign import get_grain, get_liquid

    return (
        [get_liquid(n, known["liquid"]) for n in liquids],
        [get_grain(n, known["grain"]) for n in grains],
    )


def _candidates(liquids, grains, D_range, h_range, n_D=N_D, n_h=N_H):
    """Every impact of a grid over the liquids and beds (records), sizes and heights."""
    import pandas as pd

    rows = []
    Ds = np.geomspace(D_range[0], D_range[1], n_D)
    hs = np.geomspace(h_range[0], h_range[1], n_h)
    for liq in liquids:
        ln = liq.name
        for gr in grains:
            gn = gr.name
            for D in Ds:
                U = np.asarray(ph.velocity_from_height(hs, np.full(n_h, D), np.full(n_h, liq.rho)))
                E = np.asarray(ph.impact_energy(U, np.full(n_h, D), np.full(n_h, liq.rho)))
                for h, e in zip(hs, E):
                    rows.append(
                        dict(
                            liquid=ln,
                            grain=gn,
                            D=D,
                            h=h,
                            E=float(e),
                            rho=liq.rho,
                            sigma=liq.sigma,
                            eta=liq.eta,
                            d_grain=gr.d_grain,
                            rho_grain=gr.rho_grain,
                            phi=gr.phi,
                        )
                    )
    return pd.DataFrame(rows)


def _impact(table) -> ph.Impact:
    return ph.Impact(*(np.asarray(table[k].values, dtype=float) for k in ph.impact.FIELDS))


def _predictions(fit, x: ph.Impact, n=DRAWS):
    """(ln D_c means (draws, candidates), sigma_Dc (draws,), all posterior draws) of a fit."""
    from ..inference.curves import law_curves

    law = ph.get_law(fit.spec.law)
    post = fit.datatree["posterior"]
    total = post.sizes["chain"] * post.sizes["draw"]
    pick = np.linspace(0, total - 1, min(n, total)).astype(int)
    names = [*law.param_names, "sigma_Dc"]
    draws = {
        k: np.asarray(post[k].values).reshape(-1)[pick] for k in post.data_vars if post[k].ndim == 2
    }
    for k in names:  # a constant held fixed by its prior has no draws: its value
        spec = fit.priors.get(k, {})
        if k not in draws and spec.get("dist") == "fixed":
            draws[k] = np.full(pick.size, float(spec["value"]))
    missing = [k for k in names if k not in draws]
    if missing:
        raise InputError(f"the fit of {fit.spec.law} has no posterior draws of {missing[0]}")
    p = {k: draws[k] for k in law.param_names}
    mu = law_curves(law, p, x, ("Dc",))["Dc"]
    return mu, draws["sigma_Dc"], draws


def _lognorm(y, mu, sigma):
    return -0.5 * ((y - mu) / sigma) ** 2 - np.log(sigma) - 0.5 * math.log(2 * math.pi)


def _logsumexp(a, axis):
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    return np.squeeze(m, axis) + np.log(np.sum(np.exp(a - m), axis=axis))


class _Discriminate:
    """Joint expected log Bayes factor of the true model of batches, greedily extended."""

    def __init__(self, preds, weights, rng):
        self.w = np.asarray(weights, dtype=float)
        self.M = len(preds)
        half = [mu.shape[0] // 2 for mu, _ in preds]
        self.gen = [(mu[:h], s[:h]) for (mu, s), h in zip(preds, half)]
        self.ev = [(mu[h:], s[h:]) for (mu, s), h in zip(preds, half)]
        X = preds[0][0].shape[1]
        # per generating model m: outcome draws and their log densities under every model
        self.ll, self.cum = [], []
        for mu_g, s_g in self.gen:
            pick = rng.integers(0, mu_g.shape[0], OUTCOMES)
            y = mu_g[pick] + s_g[pick, None] * rng.standard_normal((OUTCOMES, X))
            ll = np.stack(
                [_lognorm(y[:, None, :], mu_e[None], s_e[None, :, None]) for mu_e, s_e in self.ev],
                axis=1,
            )  # (outcomes, models, evaluation draws, candidates)
            self.ll.append(ll)
            self.cum.append(np.zeros(ll.shape[:3]))

    def scores(self):
        """(score, se) of adding each candidate to the batch so far: (X,), (X,)."""
        total, var = 0.0, 0.0
        for m in range(self.M):
            joint = self.cum[m][..., None] + self.ll[m]  # (Y, M, S, X)
            S = joint.shape[2]
            log_p = _logsumexp(joint, axis=2) - math.log(S)  # (Y, M, X)
            # the other models, weighted by their probabilities among themselves
            others = np.log(np.maximum(np.delete(self.w, m), 1e-300))
            others = others - _logsumexp(others, axis=0)
            rest = _logsumexp(np.delete(log_p, m, axis=1) + others[None, :, None], axis=1)
            contrib = log_p[:, m, :] - rest  # (Y, X): the log Bayes factor of the truth
            total = total + self.w[m] * contrib.mean(axis=0)
            var = var + self.w[m] ** 2 * contrib.var(axis=0) / contrib.shape[0]
        return total, np.sqrt(var)

    def add(self, j):
        for m in range(self.M):
            self.cum[m] += self.ll[m][..., j]


class _Constrain:
    """Expected posterior sd of one constant after a batch: the posterior draws' covariance
    updated by the impacts' D_c, linearised about the draws (exact for a log-linear law
    with Gaussian posterior; the nonlinearity's residual is added to the noise). Its
    Monte Carlo error is the spread over bootstrap resamples of the draws."""

    BOOT = 16

    def __init__(self, theta, target, mu, sigma, rng):
        S = theta.shape[0]
        self.t = target
        samples = [np.arange(S)] + [rng.integers(0, S, S) for _ in range(self.BOOT)]
        self.cov, self.J, self.noise = [], [], []
        for idx in samples:
            th, m = theta[idx], mu[idx]
            th_c, m_c = th - th.mean(0), m - m.mean(0)
            cov = np.atleast_2d(np.cov(th, rowvar=False))
            J, *_ = np.linalg.lstsq(th_c, m_c, rcond=None)  # (p, X)
            resid = np.var(m_c - th_c @ J, axis=0)
            self.cov.append(cov)
            self.J.append(J)
            self.noise.append(np.mean(sigma[idx] ** 2) + resid)
        # the sd before any planned impact: scores are reductions from it (cumulative)
        self.sd_before = [float(np.sqrt(c[target, target])) for c in self.cov]

    def _score(self, b):
        cov, J = self.cov[b], self.J[b]
        cj = cov @ J  # (p, X)
        denom = np.einsum("px,px->x", J, cj) + self.noise[b]
        var = cov[self.t, self.t] - cj[self.t] ** 2 / denom
        return self.sd_before[b] - np.sqrt(np.maximum(var, 0.0))

    def scores(self):
        boot = np.array([self._score(b) for b in range(1, len(self.cov))])
        return self._score(0), boot.std(axis=0)

    def add(self, j):
        for b in range(len(self.cov)):
            cj = self.cov[b] @ self.J[b][:, j]
            denom = self.J[b][:, j] @ cj + self.noise[b][j]
            self.cov[b] = self.cov[b] - np.outer(cj, cj) / denom


def plan(
    fits,
    goal="discriminate",
    *,
    budget=20,
    param=None,
    liquids=None,
    grains=None,
    D_range=D_RANGE,
    h_range=H_RANGE,
    weights=None,
    seed=0,
) -> Plan:
    """Choose ``budget`` impacts for ``goal`` from the fits (a dict name -> fit, or a list).

    ``liquids`` and ``grains`` are the materials the lab has (default: the campaign's);
    ``D_range`` and ``h_range`` (metres) bound drop sizes and release heights; ``weights``
    the models' probabilities (default: their pseudo-BMA weights from PSIS-LOO).
    """
    import pandas as pd

    if not isinstance(fits, dict):
        fits = {f.spec.law: f for f in fits}
    if goal not in GOALS:
        raise InputError(f"unknown goal {goal!r}; use discriminate or constrain")
    if not (isinstance(budget, int) and budget >= 1):
        raise InputError(f"--budget must be a whole number of at least 1 (got {budget!r})")
    check_ranges(D_range, h_range)
    first = next(iter(fits.values()))
    const = first.datatree["constant_data"]
    liquids = list(liquids or sorted(set(const["impact_liquid"].values.astype(str))))
    grains = list(grains or sorted(set(const["impact_grain"].values.astype(str))))
    known = merge_materials(fit_materials(fits.values()))
    cand = _candidates(*lab_materials(known, liquids, grains), D_range, h_range)
    x = _impact(cand)
    rng = np.random.default_rng(seed)
    notes = []
    if goal == "discriminate":
        if len(fits) < 2:
            raise InputError("discriminate needs at least two models, e.g. --models sh,quarter")
        if weights is None:
            from ..comparison import compare

            result = compare(fits, criteria=("loo",), seed=seed)
            weights = {m.model: m.weight_pseudo_bma for m in result.models}
            notes.append(f"model weights (pseudo-BMA from PSIS-LOO): {weights}")
        names = list(fits)
        w = np.array([weights[n] for n in names], dtype=float)
        w = w / w.sum()
        preds = [_predictions(fits[n], x)[:2] for n in names]
        scorer: _Discriminate | _Constrain = _Discriminate(preds, w, rng)
        unit = "nats of expected log Bayes factor"
    else:
        names = list(fits)[:1]
        f = fits[names[0]]
        if param is None:
            raise InputError("constrain needs the constant to pin down, e.g. --goal constrain beta")
        law = ph.get_law(f.spec.law)
        mu, sigma, draws = _predictions(f, x, n=2 * DRAWS)
        free = [k for k in law.param_names if np.ptp(draws[k]) > 0]
        if param not in free:
            raise InputError(
                f"constrain works on the constants of the {f.spec.law} law that D_c impacts "
                f"inform ({', '.join(free)}), not {param!r}"
            )
        theta = np.column_stack([draws[k] for k in free])
        scorer = _Constrain(theta, free.index(param), mu, sigma, rng)
        w = np.array([1.0])
        unit = f"sd of {param}"
    single, single_err = scorer.scores()
    cand["score"], cand["score_err"] = single, single_err
    chosen: list = []
    rows: list = []
    previous = 0.0
    if budget > len(cand):
        raise InputError(f"--budget {budget} exceeds the {len(cand)} candidate impacts")
    for _ in range(budget):
        score, err = scorer.scores()
        score[chosen] = -np.inf  # each candidate once
        j = int(np.argmax(score))
        scorer.add(j)
        chosen.append(j)
        rows.append(
            {
                **cand.iloc[j][["liquid", "grain", "D", "h", "E"]].to_dict(),
                "gain": float(score[j]),
                "gain_err": float(err[j]),
                "step": float(score[j] - previous),
            }
        )
        previous = float(score[j])
    impacts = pd.DataFrame(rows)
    notes.append(
        f"scores in {unit}; {OUTCOMES} simulated outcomes per model, "
        f"{DRAWS // 2} posterior draws to score them"
    )
    return Plan(goal, names, dict(zip(names, w.tolist())), param, impacts, cand, notes)


def random_impacts(liquids, grains, D_range, h_range, n, seed=0):
    """``n`` impacts drawn uniformly (log-uniformly in D and h) from the same ranges."""
    import pandas as pd

    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {
            "liquid": rng.choice(list(liquids), n),
            "grain": rng.choice(list(grains), n),
            "D": np.exp(rng.uniform(np.log(D_range[0]), np.log(D_range[1]), n)),
            "h": np.exp(rng.uniform(np.log(h_range[0]), np.log(h_range[1]), n)),
        }
    )


def header_unit(campaign, column="h", default="cm") -> str:
    """The unit of ``column`` in a campaign's impacts file header (``h [cm]`` -> ``cm``)."""
    import csv

    from ..campaign.load import locate

    try:
        impacts, _ = locate(campaign)
        with open(impacts, encoding="utf-8-sig") as f:
            lines = (line for line in f if line.strip() and not line.lstrip().startswith("#"))
            header = next(csv.reader(lines))
    except (OSError, StopIteration, InputError):
        return default
    for cell in header:
        name, _, unit = cell.partition("[")
        if name.strip() == column:
            return unit.rstrip("] ").strip() or "m"
    return default


def plan_table(p: Plan, h_unit="cm", run="plan"):
    """The plan in the campaign CSV format: liquid, grain, run, D [mm], h [h_unit]."""
    import pandas as pd

    from ..campaign.units import unit_factor

    f = unit_factor(h_unit, "length", "the campaign's h column")
    t = p.impacts
    return pd.DataFrame(
        {
            "liquid": t.liquid,
            "grain": t.grain,
            "run": run,
            "D [mm]": np.round(t.D * 1e3, 4),
            f"h [{h_unit}]": [float(f"{v:.4g}") for v in t.h / f],
            "score": np.round(t.gain, 4),  # not campaign columns: ignored on loading
            "score_mcse": np.round(t.gain_err, 4),
        }
    )


def write_plan(p: Plan, path, h_unit="cm", force=False, inputs=()):
    """Write the plan as a campaign CSV (atomically; never over a file without ``force``)."""
    from pathlib import Path

    from ..base.atomic import GENERATOR, atomic_path, check_writable

    check_writable(path, force, inputs=inputs, kind="table")
    table = plan_table(p, h_unit)
    head = (
        f"# {GENERATOR} design plan: goal {p.goal}"
        + (f" {p.param}" if p.param else "")
        + f", models {', '.join(p.models)}; measure Dc (and what else you can) and append\n"
    )
    with atomic_path(path, force=force, inputs=inputs, kind="table") as tmp:
        Path(tmp).write_text(head + table.to_csv(index=False), encoding="utf-8")
    return Path(path)


DEMO_GRAINS = ("alumina-200um", "zirconia-200um")  # beds of other densities a lab could add


def _with_impacts(ds, new, folder):
    """The campaign's D_c measurements and ``new`` ones (SI table) as one campaign folder."""
    import pandas as pd

    from ..campaign import load_campaign
    from ..campaign.simulate import write_campaign

    old = pd.DataFrame(
        {
            "liquid": ds.liquid.values.astype(str),
            "grain": ds.grain.values.astype(str),
            "run": ds.run.values.astype(str) if "run" in ds.coords else "campaign",
            "D": ds.D.values,
            "h": ds.h.values,
            "Dc": ds.Dc.values,
        }
    )
    both = pd.concat([old, new[["liquid", "grain", "run", "D", "h", "Dc"]]], ignore_index=True)
    write_campaign(folder, both, None, {"title": folder.name, "synthetic": True})
    return load_campaign(folder)


def demo(out, *, budget=20, force=False, say=print, sampling=None, **options):
    """The demonstration on ``quarter-demo``: a plan that would separate quarter
    from power-e, and a simulated follow-up of the plan against as many random impacts.
    ``sampling`` (or its fields as keyword ``options``) is every fit's; its seed also
    seeds the plan and the simulations."""
    import html
    import json
    import tempfile
    import time
    from pathlib import Path

    from ..base.atomic import atomic_path, check_writable
    from ..base.paths import data_dir
    from ..campaign import load_campaign
    from ..campaign.load import read_toml
    from ..campaign.simulate import simulate
    from ..comparison import compare
    from ..inference import fit
    from . import html_pages as pages

    check_writable(out, force, directory=True)
    t0 = time.perf_counter()
    where = data_dir() / "quarter-demo"
    ds = load_campaign(where)
    truth = read_toml(where / "campaign.toml")["truth"]
    models = [Model(law, observables=("Dc",)) for law in ("quarter", "power-e")]
    sampling = sampling_of(sampling, **options)
    seed = sampling.seed
    say("fitting quarter and power-e to quarter-demo (D_c) ...")
    fits = {m.law: fit(ds, m, sampling=sampling) for m in models}
    before = compare(fits, criteria=("loo",), seed=seed)
    liquids = sorted(set(ds.liquid.values.astype(str)))
    grains = [*sorted(set(ds.grain.values.astype(str))), *DEMO_GRAINS]
    say(f"scoring {len(liquids) * len(grains) * N_D * N_H} candidate impacts ...")
    p = plan(fits, "discriminate", budget=budget, liquids=liquids, grains=grains, seed=seed)
    rand = random_impacts(liquids, grains, D_RANGE, H_RANGE, budget, seed=seed + 1)
    verdicts = {"campaign alone": before}
    with tempfile.TemporaryDirectory() as tmp:
        for name, impacts in (("plus the plan", p.impacts), ("plus random impacts", rand)):
            say(
                f"simulating the campaign {name} from the truth (quarter, K = "
                f"{truth['params']['K']}) and comparing again ..."
            )
            design = impacts[["liquid", "grain", "D", "h"]].assign(run=name.split()[-1])
            sim, _, _ = simulate("quarter", truth["params"], design=design, seed=seed + 7)
            both = _with_impacts(ds, sim, Path(tmp) / name.replace(" ", "-"))
            verdicts[name] = compare(
                {m.law: fit(both, m, sampling=sampling) for m in models},
                criteria=("loo",),
                seed=seed,
            )
    rows = []
    for name, r in verdicts.items():
        runner = r.models[1]
        rows.append(
            (
                name,
                r.best,
                f"{-runner.elpd_diff:.1f} ± {runner.dse:.1f}",
                f"{r.models[0].weight:.2f}",
                r.verdict,
            )
        )
    wall = time.perf_counter() - t0
    fig = plots.design_scores(p)
    png = pages.png(fig)
    h_unit = header_unit(where)
    table = plan_table(p, h_unit)
    with atomic_path(out, force=force, directory=True) as tmp:
        tmp = Path(tmp)
        write_plan(p, tmp / "plan.csv", h_unit)
        (tmp / "scores.png").write_bytes(png)
        (tmp / "summary.json").write_text(
            json.dumps(
                {
                    "plan": p.impacts.to_dict(orient="records"),
                    "weights": p.weights,
                    "verdicts": {
                        k: {
                            "best": v.best,
                            "elpd_diff": v.models[1].elpd_diff,
                            "dse": v.models[1].dse,
                            "verdict": v.verdict,
                        }
                        for k, v in verdicts.items()
                    },
                    "wall_s": wall,
                    "notes": p.notes,
                },
                indent=2,
                default=float,
            )
        )
        body = (
            f"<p>{html.escape(before.verdict)}</p>"
            "<h2>Candidates and the plan</h2>"
            + pages.img(png)
            + "<h2>The plan</h2>"
            + pages.table(list(table.columns), table.values.tolist())
            + "<h2>A simulated follow-up (synthetic: the truth is quarter)</h2>"
            + pages.table(
                ("campaign", "best", "lead in elpd_loo (nats)", "weight", "verdict"), rows
            )
            + "<p>"
            + "<br>".join(html.escape(n) for n in p.notes)
            + f"<br>{wall:.0f} s</p>"
        )
        (tmp / "report.html").write_text(
            pages.page(
                "design", body, "What should be measured next? quarter-demo: quarter or power-e"
            ),
            encoding="utf-8",
        )
    say(f"wrote {out} ({wall:.0f} s)")
    return p, verdicts
