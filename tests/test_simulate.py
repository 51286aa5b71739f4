"""Simulation: reproducible, truthful to its law, readable as a campaign."""

import json

import numpy as np
import pytest

from crater_infer import InputError, get_liquid, load_campaign, simulate, simulate_campaign
from crater_infer import physics as ph
from crater_infer.cli import main


def test_same_seed_same_bits_different_seed_different(tmp_path):
    a = simulate("sh", design="small", seed=3)[0]
    b = simulate("sh", design="small", seed=3)[0]
    c = simulate("sh", design="small", seed=4)[0]
    assert a.equals(b) and not a.equals(c)
    simulate_campaign(tmp_path / "x", "sh", design="small", seed=3)
    simulate_campaign(tmp_path / "y", "sh", design="small", seed=3)
    for f in ("impacts.csv", "transitions.csv", "campaign.toml"):
        assert (tmp_path / "x" / f).read_bytes() == (tmp_path / "y" / f).read_bytes()


def test_simulated_diameters_follow_the_law():
    impacts, _, truth = simulate("sh", design="zhao2015", seed=0, noise={"sigma_Dc": 0.05})
    # regress log(Dc/D) on log Pi: slope beta, intercept log C, residual sd ~ sigma_Dc
    r = np.array([get_liquid(n).rho for n in impacts.liquid])
    E = np.asarray(ph.impact_energy(ph.velocity_from_height(impacts.h, impacts.D, r), impacts.D, r))
    x = np.asarray(ph.log_pi_group(E, impacts.D.to_numpy(), r))
    y = np.log(impacts.Dc / impacts.D)
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    assert slope == pytest.approx(0.17, abs=0.005)
    assert np.exp(intercept) == pytest.approx(1.74, rel=0.03)
    assert resid.std() == pytest.approx(0.05, rel=0.15)
    assert truth["params"]["beta"] == 0.17 and truth["law"] == "sh"


def test_regimes_depths_and_residues():
    impacts, transitions, _ = simulate("sh", design="zhao2015", seed=1)
    below = impacts.morphology.isin(["ring", "pellet"])
    assert impacts.Dg[below].notna().all() and impacts.Dg[~below].isna().all()
    assert impacts.dc.notna().sum() > 50 and impacts.dc.isna().sum() > 50
    assert set(impacts.morphology) == {"ring", "pellet", "asymmetric", "splash"}
    measured = impacts.dc.notna()
    assert (impacts.dc[measured] < impacts.Dc[measured]).all()
    assert len(transitions) == len(impacts.drop_duplicates(["liquid", "grain", "D"]))


def test_cli_simulate_writes_a_campaign_validate_accepts(tmp_path, capsys):
    out = tmp_path / "camp"
    assert main(["simulate", "--model", "sh", "--seed", "1", "--out", str(out)]) == 0
    assert main(["validate", str(out)]) == 0
    assert (
        main(["simulate", "--model", "quarter", "--params", "K=1.6", "--out", str(tmp_path / "q")])
        == 0
    )
    assert json.loads(load_campaign(tmp_path / "q").attrs["truth"])["law"] == "quarter"
    ds = load_campaign(out)
    truth = json.loads(ds.attrs["truth"])
    assert truth["seed"] == 1 and truth["law"] == "sh" and "version" in truth
    assert ds.attrs["synthetic"] == 1


def test_cli_simulate_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "camp"
    out.mkdir()
    (out / "mine.txt").write_text("precious")
    assert main(["simulate", "--seed", "1", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (out / "mine.txt").read_text() == "precious"
    # --force replaces only what crater-infer wrote: never a folder holding a user's file
    argv = ["simulate", "--seed", "1", "--design", "small", "--out", str(out), "--force"]
    assert main(argv) == 2 and "not written by crater-infer" in capsys.readouterr().err
    assert (out / "mine.txt").read_text() == "precious"
    (out / "mine.txt").unlink()
    out.rmdir()
    assert main(argv[:-1]) == 0 and (out / "impacts.csv").exists()
    first = (out / "impacts.csv").read_text()
    argv[2] = "2"
    assert main(argv) == 0 and (out / "impacts.csv").read_text() != first  # ours: replaced
    assert [p.name for p in tmp_path.iterdir()] == ["camp"]  # no temporary left behind


@pytest.mark.parametrize(
    "law", ["quarter", "spreading", "sh-free", "power-e", "sh-derived", "spreading-clanet"]
)
def test_every_law_simulates(law, tmp_path):
    impacts, _, truth = simulate(law, design="small", seed=0)
    assert np.isfinite(impacts.Dc).all() and (impacts.Dc > 0).all()
    assert truth["law"] == law


def test_bad_simulation_requests():
    with pytest.raises(InputError, match="unknown design"):
        simulate("sh", design="huge")
    with pytest.raises(InputError, match="unknown law"):
        simulate("sh3")
    with pytest.raises(InputError, match="phi_c = 1.5 is not a packing fraction"):
        simulate("sh", {"phi_c": 1.5}, design="small")
    with pytest.raises(InputError, match="A = -1: A must be positive"):
        simulate("sh", {"A": -1.0}, design="small")
    with pytest.raises(InputError, match="'betta': not a parameter of the sh simulation"):
        simulate("sh", {"betta": 0.2}, design="small")
    with pytest.raises(InputError, match="seed must be a whole number"):
        simulate("sh", seed=-1, design="small")
