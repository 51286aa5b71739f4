"""Simulated campaigns from any crater law, with the forward model the likelihood uses."""

import math
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import tomli_w

from .. import physics as ph
from .._version import __version__
from ..base.atomic import check_writable, write_result
from ..errors import InputError
from .load import load_campaign
from .materials import get_grain, get_liquid

DEFAULT_NOISE = {
    "sigma_Dc": 0.05,  # relative scatter of crater diameters
    "sigma_dc": 0.06,  # relative scatter of crater depths
    "sigma_Dg": 0.06,  # relative scatter of residue diameters
    "sigma_Estar": 0.10,  # relative scatter of the transition energy (per impact and measured)
    "resolution_plane": 20e-6,  # profilometer resolution in the plane [m] (Zhao et al. 2015)
    "resolution_depth": 0.4e-6,  # profilometer resolution in depth [m]
    "h_rel": 0.0,  # relative uncertainty of release heights (> 0 writes an h_err column)
    "D_rel": 0.0,  # relative uncertainty of drop sizes (> 0 writes a D_err column)
}
# Marble bounce window (depths are visible only then), as fractions of E*: for a 3.1 mm
# water drop on 90 um beads the paper sees bouncing from 1.9e-6 J, E* being about 5e-5 J.
BOUNCE_WINDOW = (0.037, 1.0)
# Morphology thresholds as fractions of the impact's E*: ring below 0.3 E* (Fig. 2A, B),
# pellet up to E*, asymmetric up to 1.9 E* (crown break-up at 9.7e-5 J), then splash.
PELLET_FROM, SPLASH_FROM = 0.3, 1.9


@dataclass(frozen=True)
class Block:
    """One part of a design: every liquid x grain x drop size x release height."""

    liquids: tuple[str, ...]
    grains: tuple[str, ...]
    D: tuple[float, ...]  # [m]
    h: tuple[float, ...]  # [m]


@dataclass(frozen=True)
class Design:
    """An experimental design: a list of blocks."""

    name: str
    blocks: tuple[Block, ...]


def _heights(lo, hi, n):
    return tuple(float(x) for x in np.geomspace(lo, hi, n))


LIQUIDS_9 = (
    "water",
    "methanol",
    "ethanol",
    "ethylene-glycol",
    "glycerol-20wt",
    "glycerol-50wt",
    "glycerol-80wt",
    "mineral-oil",
    "sds-solution",
)
GRAINS_7 = (
    "glass-45um",
    "glass-90um",
    "glass-215um",
    "glass-427um",
    "glass-725um",
    "glass-90um-hydrophobic",
    "glass-215um-hydrophobic",
)

DESIGNS = {
    # The seed paper's design: water on 90 um beads at six drop sizes over the full height
    # range, then the other liquids and the other beds at three drop sizes.
    "zhao2015": Design(
        "zhao2015",
        (
            Block(
                ("water",),
                ("glass-90um",),
                (1.4e-3, 2.0e-3, 2.6e-3, 3.1e-3, 3.9e-3, 4.6e-3),
                _heights(1.8e-3, 12.0, 20),
            ),
            Block(
                LIQUIDS_9[1:], ("glass-90um",), (2.0e-3, 3.1e-3, 4.0e-3), _heights(5e-3, 12.0, 9)
            ),
            Block(
                ("water",),
                tuple(g for g in GRAINS_7 if g != "glass-90um"),
                (2.0e-3, 3.1e-3, 4.0e-3),
                _heights(5e-3, 12.0, 9),
            ),
        ),
    ),
    # A small multi-liquid, multi-grain design for demonstrations and tests.
    "small": Design(
        "small",
        (
            Block(
                ("water", "ethanol", "glycerol-50wt", "glycerol-80wt"),
                ("glass-90um", "glass-427um"),
                (2.0e-3, 3.1e-3, 4.0e-3),
                _heights(5e-3, 12.0, 8),
            ),
        ),
    ),
    # One liquid on one bed over a narrow range of heights: a design that cannot tell laws apart.
    "narrow": Design(
        "narrow", (Block(("water",), ("glass-90um",), (3.1e-3,), _heights(0.05, 0.2, 40)),)
    ),
}


def get_design(name: str) -> Design:
    """The named design; a clear error listing the names otherwise."""
    if name not in DESIGNS:
        raise InputError(f"unknown design {name!r}; choose one of {', '.join(DESIGNS)}")
    return DESIGNS[name]


def _design_table(design) -> pd.DataFrame:
    """The impacts of a design: a :class:`Design`, or a table of them (a DataFrame with
    ``liquid``, ``grain``, ``run``, ``D`` and ``h`` in metres, e.g. a campaign's own)."""
    if isinstance(design, pd.DataFrame):
        missing = [c for c in ("liquid", "grain", "run", "D", "h") if c not in design.columns]
        if missing:
            raise InputError(f"a design table needs the columns {', '.join(missing)}")
        return design[["liquid", "grain", "run", "D", "h"]].reset_index(drop=True)
    rows = []
    for b, block in enumerate(design.blocks):
        for liquid in block.liquids:
            for grain in block.grains:
                run = f"b{b + 1}-{liquid}-{grain}"
                for D in block.D:
                    for h in block.h:
                        rows.append((liquid, grain, run, D, h))
    return pd.DataFrame(rows, columns=["liquid", "grain", "run", "D", "h"])


POSITIVE_PRIORS = ("lognormal", "halfnormal")  # a parameter with such a prior is positive


def _users():
    """The user's registered observables (simulated after every shipped one)."""
    return [o for n, o in ph.OBSERVABLES.items() if n not in ph.observables.SHIPPED]


def truth_params(law: ph.Law, params=None) -> dict:
    """The law's defaults and the paper's shared constants, replaced by ``params``."""
    p = {
        **{n: ph.PAPER_CONSTANTS[n] for n in ph.SHARED_CONSTANTS},
        **{n: spec.default for n, spec in law.params.items()},
        **{n: v for o in _users() for n, v in o.defaults.items() if n != o.scatter},
    }
    unknown = [n for n in (params or {}) if n not in p]
    if unknown:
        raise InputError(
            f"{', '.join(map(repr, unknown))}: not a parameter of the {law.name} simulation; "
            f"its parameters: {', '.join(p)}"
        )
    p.update(params or {})
    p = {k: float(v) for k, v in p.items()}
    positive = [n for n, spec in law.params.items() if spec.prior["dist"] in POSITIVE_PRIORS]
    for name in (*positive, "alpha", "C1", "C2", "A"):
        if not (p[name] > 0 and math.isfinite(p[name])):
            raise InputError(f"{name} = {p[name]:g}: {name} must be positive and finite")
    if not 0 < p["phi_c"] < 1:
        raise InputError(f"phi_c = {p['phi_c']:g} is not a packing fraction; it lies in (0, 1)")
    bad = [n for n, v in p.items() if not math.isfinite(v)]
    if bad:
        raise InputError(f"{bad[0]} = {p[bad[0]]}: simulation parameters must be finite")
    return p


_TRUTH: dict = {}  # law name -> (law, its compiled _truth)


def _truth(law, params, x, configs, width):
    """The law's sizes and E* at every impact and E* at every configuration, noise-free:
    compiled once per law and design shape (a calibration's hundreds of simulations share
    it; evaluated op by op, the E* solves alone took 0.4 s a simulation)."""
    hit = _TRUTH.get(law.name)
    if hit is None or hit[0] is not law:  # (a user law registered again is traced anew)

        def truth(params, x, configs, width):
            log = ph.log_observables(law, params, x, width=width)
            log_estar, ok = ph.log_transition_energy(law, params, x)
            return log, log_estar, ok, ph.log_transition_energy(law, params, configs)[0]

        hit = _TRUTH[law.name] = (law, jax.jit(truth, static_argnames="width"))
    return hit[1](params, x, configs, width)


def simulate(
    law: str = "sh",
    params=None,
    *,
    design="zhao2015",
    seed: int = 0,
    noise=None,
    width: float = ph.MARBLE_WIDTH,
    materials=None,
) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Simulate a campaign: (impacts, transitions, truth).

    ``impacts`` and ``transitions`` are tables in SI in the campaign format; ``truth``
    records the law, parameters, noise, seed, design and package version. The same
    ``seed`` gives the same campaign to the bit.

    Noise: log-normal relative scatter (``sigma_Dc``, ``sigma_dc``, ``sigma_Dg``) plus the
    profilometer's absolute resolution (20 um in the plane, 0.4 um in depth) as Gaussian
    errors, which the rows state as ``Dc_err``, ``dc_err``, ``Dg_err``. Each impact has its
    own jamming energy, log-normal about E* with scatter ``sigma_Estar``: below it the
    residue is measured and the morphology is ring or pellet, above it asymmetric or
    splash. Depths are measured only where the marble bounces (``BOUNCE_WINDOW``).

    ``materials``: liquids and beds of the lab's own beside the registry's,
    ``{"liquid": {name: {"rho", "sigma", "eta", "source"}}, "grain": {name: {"d_grain",
    "rho_grain", "phi", "source"}}}``, as a campaign's ``materials.csv`` defines them.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a whole number of at least 0 (got {seed!r})")
    the_law = ph.get_law(law)
    truth = truth_params(the_law, params)
    nz = {**DEFAULT_NOISE, **{o.scatter: o.defaults[o.scatter] for o in _users()}, **(noise or {})}
    design = get_design(design) if isinstance(design, str) else design
    rng = np.random.Generator(np.random.PCG64(seed))

    t = _design_table(design)
    own = materials or {}
    liquids = {n: get_liquid(n, own.get("liquid")) for n in t.liquid.unique()}
    grains = {n: get_grain(n, own.get("grain")) for n in t.grain.unique()}
    for prop in ("rho", "sigma", "eta"):
        t[prop] = [getattr(liquids[n], prop) for n in t.liquid]
    for prop in ("d_grain", "rho_grain", "phi"):
        t[prop] = [getattr(grains[n], prop) for n in t.grain]
    n = len(t)

    h_true = t.h.to_numpy()
    if nz["h_rel"] > 0:
        h_true = h_true * np.exp(rng.normal(0, nz["h_rel"], n))
    D_true = t.D.to_numpy()
    if nz["D_rel"] > 0:  # drawn after the heights: a campaign without it is unchanged
        D_true = D_true * np.exp(rng.normal(0, nz["D_rel"], n))
    U = np.asarray(ph.velocity_from_height(h_true, D_true, t.rho.to_numpy()))
    E = np.asarray(ph.impact_energy(U, D_true, t.rho.to_numpy()))
    fields = {c: t[c].to_numpy() for c in ph.impact.FIELDS if c not in ("E", "D")}
    x = ph.Impact(E=E, D=D_true, **fields)
    configs = t.drop_duplicates(["liquid", "grain", "D"]).reset_index(drop=True)
    xc = ph.Impact(E=None, **{c: configs[c].to_numpy() for c in ph.impact.FIELDS if c != "E"})
    log, log_estar, ok, log_estar_c = jax.tree.map(
        np.asarray, _truth(the_law, truth, x, xc, float(width))
    )
    if not ok.all():
        raise InputError(
            "no physical jamming energy for some impacts at these parameters; check A and phi_c"
        )

    res_p, res_d = nz["resolution_plane"], nz["resolution_depth"]
    Dc = np.exp(log["Dc"] + rng.normal(0, nz["sigma_Dc"], n)) + rng.normal(0, res_p, n)
    dc = np.exp(log["dc"] + rng.normal(0, nz["sigma_dc"], n)) + rng.normal(0, res_d, n)
    Dg = np.exp(log["Dg"] + rng.normal(0, nz["sigma_Dg"], n)) + rng.normal(0, res_p, n)
    estar_i = np.exp(log_estar + rng.normal(0, nz["sigma_Estar"], n))
    below = E < estar_i
    bounce = (E > BOUNCE_WINDOW[0] * np.exp(log_estar)) & (E < BOUNCE_WINDOW[1] * np.exp(log_estar))
    morphology = np.where(
        below,
        np.where(E < PELLET_FROM * estar_i, "ring", "pellet"),
        np.where(E < SPLASH_FROM * estar_i, "asymmetric", "splash"),
    )
    impacts = pd.DataFrame(
        {
            "liquid": t.liquid,
            "grain": t.grain,
            "run": t.run,
            "D": t.D,
            "h": t.h,
            "Dc": Dc,
            "dc": np.where(bounce, dc, np.nan),
            "Dg": np.where(below, Dg, np.nan),
            "morphology": morphology,
            "Dc_err": res_p,
            "dc_err": np.where(bounce, res_d, np.nan),
            "Dg_err": np.where(below, res_p, np.nan),
        }
    )
    if nz["h_rel"] > 0:
        impacts["h_err"] = nz["h_rel"] * t.h.to_numpy()
    if nz["D_rel"] > 0:  # the recorded D is the nominal one, as h is
        impacts["D_err"] = nz["D_rel"] * t.D.to_numpy()
    for o in _users():  # after every shipped draw: the shipped columns stay as they were
        value = np.exp(log[o.name] + rng.normal(0, nz[o.scatter], n))
        impacts[o.name] = np.where(below, value, np.nan) if o.below_estar else value

    transitions = pd.DataFrame(
        {
            "liquid": configs.liquid,
            "grain": configs.grain,
            "D": configs.D,
            "Estar": np.exp(log_estar_c + rng.normal(0, nz["sigma_Estar"], len(configs))),
        }
    )
    record = {
        "law": the_law.name,
        "params": truth,
        "noise": nz,
        "seed": int(seed),
        "design": getattr(design, "name", "table"),
        "marble_width": float(width),
        "version": __version__,
        "bounce_window": list(BOUNCE_WINDOW),
        "morphology_thresholds": {"pellet_from": PELLET_FROM, "splash_from": SPLASH_FROM},
    }
    return impacts, transitions, record


_MM_COLUMNS = ("D", "h", *ph.SIZES, *(f"{n}_err" for n in ph.SIZES), "h_err", "D_err")


def _csv(table: pd.DataFrame, mm_columns) -> str:
    out = table.copy()
    renames = {}
    for c in out.columns:
        if c in mm_columns:
            out[c] = out[c] * 1e3
            renames[c] = f"{c} [mm]"
        elif c == "Estar":
            renames[c] = "Estar [J]"
        elif c in ph.OBSERVABLES and ph.OBSERVABLES[c].si_unit:  # a user's, in SI
            renames[c] = f"{c} [{ph.OBSERVABLES[c].si_unit}]"
    out = out.rename(columns=renames)
    return out.to_csv(index=False, float_format="%.10g", lineterminator="\n")


def write_campaign(
    folder, impacts, transitions=None, meta=None, force: bool = False, materials=None
) -> Path:
    """Write a campaign folder (impacts.csv, transitions.csv, campaign.toml, and
    materials.csv of the lab's own ``materials`` as :func:`simulate` takes them) atomically.

    Refuses to replace an existing folder unless ``force``; an error midway leaves nothing.
    """
    folder = Path(folder)

    def write(tmp):
        (tmp / "impacts.csv").write_text(_csv(impacts, _MM_COLUMNS), encoding="utf-8")
        if materials:
            (tmp / "materials.csv").write_text(materials_csv(materials), encoding="utf-8")
        if transitions is not None and len(transitions):
            (tmp / "transitions.csv").write_text(_csv(transitions, ("D",)), encoding="utf-8")
        (tmp / "campaign.toml").write_text(tomli_w.dumps(meta or {}), encoding="utf-8")
        try:
            load_campaign(tmp)  # what is written must read back
        except InputError as err:
            first = str(err).splitlines()[-1].replace(str(tmp), str(folder))
            truth = (meta or {}).get("truth", {}).get("params", {})
            raise InputError(
                "the simulated campaign is not one a lab could measure at "
                + ", ".join(f"{k}={v:g}" for k, v in truth.items())
                + f" ({first}); choose constants nearer the defaults"
            ) from None

    return write_result(folder, write, force=force, directory=True)


def _within_priors(law: ph.Law, params: dict) -> None:
    """Refuse a simulated truth outside the support of its uniform prior (e.g. beta in
    [1/7, 1/4]): no fit could recover it, and the craters are rarely a lab's."""
    for name, value in params.items():
        prior = law.params[name].prior if name in law.params else None
        if prior and prior["dist"] == "uniform" and not prior["low"] <= value <= prior["high"]:
            raise InputError(
                f"--params {name}={value:g} lies outside {name}'s prior, uniform on "
                f"[{prior['low']:g}, {prior['high']:g}]; choose a value inside it"
            )


def materials_csv(materials) -> str:
    """A ``materials.csv`` (SI units in the headers) of a lab's own liquids and beds."""
    import csv
    import io

    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(
        [
            "kind",
            "name",
            "rho [kg/m^3]",
            "sigma [N/m]",
            "eta [Pa s]",
            "d_grain [m]",
            "rho_grain [kg/m^3]",
            "phi",
            "source",
        ]
    )
    kinds = (("liquid", ("rho", "sigma", "eta")), ("grain", ("d_grain", "rho_grain", "phi")))
    for kind, props in kinds:
        for name, entry in materials.get(kind, {}).items():
            cells = {p: f"{float(entry[p]):.6g}" for p in props}
            row = [cells.get(p, "") for p in ("rho", "sigma", "eta", "d_grain", "rho_grain", "phi")]
            w.writerow([kind, name, *row, entry.get("source", "")])
    return text.getvalue()


def simulate_campaign(
    folder,
    law="sh",
    params=None,
    *,
    design="zhao2015",
    seed=0,
    noise=None,
    width=ph.MARBLE_WIDTH,
    title=None,
    force=False,
) -> Path:
    """Simulate a campaign and write it as a campaign folder, labelled synthetic."""
    check_writable(folder, force, directory=True)  # before the work, not after it
    _within_priors(ph.get_law(law), params or {})
    impacts, transitions, truth = simulate(
        law, params, design=design, seed=seed, noise=noise, width=width
    )
    design_name = truth["design"]
    meta = {
        "title": title or f"synthetic {law} campaign ({design_name} design, seed {seed})",
        "who": "crater-infer simulate",
        "when": "",
        "synthetic": True,
        "notes": (
            f"SYNTHETIC: generated by crater-infer simulate from the {law} law; "
            "these are not measurements."
        ),
        "truth": truth,
    }
    if not all(math.isfinite(v) for v in truth["params"].values()):
        raise InputError("simulation parameters must be finite")
    return write_campaign(folder, impacts, transitions, meta, force=force)
