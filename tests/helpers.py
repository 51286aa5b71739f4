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
