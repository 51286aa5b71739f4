"""Shared builders of small campaigns for the tests."""

import shutil
from pathlib import Path

import numpy as np

import crater_infer as ci
from crater_infer import load_campaign
from crater_infer import physics as ph
from crater_infer.campaign.simulate import Block, Design, simulate, write_campaign

DATA = Path(__file__).resolve().parents[1] / "data"
SHIPPED_LAWS = [n for n, law in ph.LAWS.items() if law.origin == ph.laws.SHIPPED]
WATER = (998.2, 0.07274, 1.002e-3)
GLASS90 = (90e-6, 2520.0, 0.60)


def impact(E=None, D=3.1e-3, liquid=WATER, grain=GLASS90) -> ph.Impact:
    """An impact (or a configuration, without E) of a liquid on a bed."""
    return ph.Impact.of(
        E=E,
        D=D,
        rho=liquid[0],
        sigma=liquid[1],
        eta=liquid[2],
        d_grain=grain[0],
        rho_grain=grain[1],
        phi=grain[2],
    )


def defaults(law) -> dict:
    """A law's default parameter values."""
    return {n: p.default for n, p in law.params.items()}


def campaign(
    tmp_path, law="sh", design="small", seed=0, params=None, noise=None, keep=None, name="c"
):
    """Simulate a campaign, write it, keep only the observables in ``keep``, load it."""
    impacts, transitions, truth = simulate(law, params, design=design, seed=seed, noise=noise)
    drop = {"Dc", "dc", "Dg", "morphology"} - set(keep or ("Dc", "dc", "Dg", "morphology"))
    for col in drop:
        impacts = impacts.drop(columns=[c for c in impacts.columns if c in (col, f"{col}_err")])
    if keep is not None and "Estar" not in keep:
        transitions = None
    write_campaign(tmp_path / name, impacts, transitions, {"title": name, "truth": truth})
    return load_campaign(tmp_path / name), truth


def one_line_design(liquids=("water",), grains=("glass-90um",), D=(3.1e-3,), n=30, lo=5e-3, hi=5.0):
    return Design(
        "test", (Block(tuple(liquids), tuple(grains), tuple(D), tuple(np.geomspace(lo, hi, n))),)
    )


def sh_log_pi(ds):
    return np.asarray(ph.log_pi_group(ds.E.values, ds.D.values, ds.rho.values))


def run_cli(capsys, argv):
    """(exit status, standard output, standard error) of ``crater-infer argv``."""
    from crater_infer.cli import main

    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def one_line(err, *words):
    """One error line holding every word, no traceback (a line saying the campaign's code
    runs, or does not, may precede it)."""
    assert "Traceback" not in err, err
    lines = [s for s in err.strip().splitlines() if "the campaign's code" not in s]
    assert len(lines) == 1, err
    for w in words:
        assert w in err, err


def slipped(tmp_path, row, column, cell, table="impacts.csv"):
    """The lab campaign with one cell (file row ``row``) replaced by ``cell``."""
    folder = tmp_path / "slip"
    shutil.copytree(DATA / "examples" / "lab-campaign", folder)
    path = folder / table
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row - 1].split(",")
    cells[header.index(column)] = cell
    lines[row - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return folder


LAWS_PY = """
import jax.numpy as jnp
import crater_infer as ci


def log_dc(p, x):
    return jnp.log(p["C"]) + jnp.log(x.D) + p["beta"] * (
        jnp.log(x.E) - jnp.log(x.rho * 9.81) - 4 * jnp.log(x.D)
    ) - p["kv"] * jnp.log1p(x.eta / 1e-3)


ci.register_law(
    "campaign-viscous",
    log_dc,
    {
        "C": {"prior": {"dist": "lognormal", "loc": 0.59, "scale": 0.5}, "default": 1.74},
        "beta": {"prior": {"dist": "uniform", "low": 0.1429, "high": 0.25}, "default": 0.17},
        "kv": {"prior": {"dist": "normal", "loc": 0.0, "scale": 0.2}, "default": 0.05},
    },
    prefactor="C",
)
"""


def campaign_with_laws(tmp_path, text=LAWS_PY):
    """A simulated campaign whose campaign.toml names its own laws file (``text``)."""
    folder = tmp_path / "own-law"
    ci.simulate_campaign(folder, "sh", design="small", seed=2)
    (folder / "laws.py").write_text(text)
    toml = (folder / "campaign.toml").read_text()
    (folder / "campaign.toml").write_text('[laws]\nfile = "laws.py"\n\n' + toml)
    return folder


OWN_MATERIALS = {  # a lab's own liquids and beds, none of them the registry's
    "liquid": {
        "silicone-oil-5cSt": {"rho": 913.0, "sigma": 0.0197, "eta": 4.6e-3, "source": "supplier"},
        "tap-water": {"rho": 998.0, "sigma": 0.0720, "eta": 1.0e-3, "source": "lab handbook"},
    },
    "grain": {
        "glass-100um": {"d_grain": 100e-6, "rho_grain": 2500.0, "phi": 0.60, "source": "sieved"},
        "glass-250um": {"d_grain": 250e-6, "rho_grain": 2500.0, "phi": 0.60, "source": "sieved"},
        "sand-300um": {"d_grain": 300e-6, "rho_grain": 2650.0, "phi": 0.58, "source": "quarry"},
    },
}


def own_lab(tmp_path, *, seed=5, sessions=("s1", "s2", "s3"), drift=None, name="own-lab"):
    """A campaign on the lab's own materials (materials.csv), as a lab keeps one: each drop
    its own D (nominal 2.2, 3.0 and 3.8 mm, with D_err), heights in cm (with h_err), D_c
    and D_g on every row, depths on a third, a session column; ``drift`` (session ->
    factor) scales that session's measured D_c (a camera recalibrated). Simulated from sh
    at C 1.70, beta 0.16; returns (folder, truth)."""
    import pandas as pd

    rng = np.random.Generator(np.random.PCG64(seed))
    rows = []
    for liquid in OWN_MATERIALS["liquid"]:
        for grain in OWN_MATERIALS["grain"]:
            for D in (2.2e-3, 3.0e-3, 3.8e-3):
                for h in (0.03, 0.1, 0.3, 1.0):
                    rows.append((liquid, grain, "", D * np.exp(rng.normal(0, 0.02)), h))
    t = pd.DataFrame(rows, columns=["liquid", "grain", "run", "D", "h"])
    t["D"] = np.round(t.D * 1e5) / 1e5
    truth_params = {"C": 1.70, "beta": 0.16}
    impacts, transitions, truth = simulate(
        "sh", truth_params, design=t, seed=seed, noise={"h_rel": 0.01}, materials=OWN_MATERIALS
    )
    n = len(impacts)
    session = np.array(sessions)[np.arange(n) % len(sessions)]
    Dc = impacts.Dc.to_numpy() * 1e3
    for s, factor in (drift or {}).items():
        Dc = np.where(session == s, Dc * factor, Dc)
    keep_dc = np.arange(n) % 3 == 0
    out = pd.DataFrame(
        {
            "liquid": impacts.liquid,
            "grain": impacts.grain,
            "session": session,
            "D [mm]": (impacts.D * 1e3).round(2),
            "D_err [mm]": 0.03,
            "h [cm]": (impacts.h * 1e2).round(1),
            "h_err [cm]": (impacts.h_err * 1e2).round(2),
            "Dc [mm]": Dc.round(3),
            "dc [mm]": np.where(keep_dc, (impacts.dc * 1e3).round(3), np.nan),
            "Dg [mm]": (impacts.Dg * 1e3).round(3),
        }
    )
    folder = tmp_path / name
    folder.mkdir()
    out.to_csv(folder / "impacts.csv", index=False, float_format="%.10g", lineterminator="\n")
    from crater_infer.campaign.simulate import materials_csv

    (folder / "materials.csv").write_text(materials_csv(OWN_MATERIALS))
    (folder / "campaign.toml").write_text(f'title = "{name}"\nsynthetic = true\n')
    return folder, truth_params
