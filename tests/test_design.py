"""Designing the next campaign: scores match closed forms, plans go where laws differ,
and a plan is a campaign design the lab can load."""

import numpy as np
import pytest

from crater_infer import cli, fit, load_campaign
from crater_infer import physics as ph
from crater_infer.workflows.design import plan, write_plan

from .closed_forms import PRIORS, SIGMA, regression
from .helpers import campaign


@pytest.mark.slow
def test_expected_sd_reduction_matches_the_closed_form_of_a_conjugate_model(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=21)
    ds = ds.drop_vars("Dc_err")
    f = fit(ds, "sh", priors=PRIORS["sh"], chains=4, draws=1000, seed=1)
    p = plan(
        {"sh": f},
        "constrain",
        param="beta",
        budget=1,
        liquids=["water"],
        grains=["glass-90um"],
        seed=2,
    )
    # the exact Gaussian posterior of (ln C, beta), and after one more impact at x
    _, X, _, s0 = regression(ds, "sh")
    P = np.diag(1 / s0**2) + X.T @ X / SIGMA**2
    sd_now = np.sqrt(np.linalg.inv(P)[1, 1])
    c = p.candidates
    log_pi = np.asarray(ph.log_pi_group(c.E.values, c.D.values, c.rho.values))
    exact = np.array(
        [
            sd_now - np.sqrt(np.linalg.inv(P + np.outer([1, lp], [1, lp]) / SIGMA**2)[1, 1])
            for lp in log_pi
        ]
    )
    err = c.score_err.values
    inside = np.abs(c.score.values - exact) <= 3 * err + 0.02 * exact.max()
    assert inside.mean() >= 0.9, (c.score.values[:5], exact[:5], err[:5])
    # and the best candidates are the exact ones': far from the campaign's energies
    assert exact[np.argmax(c.score.values)] >= 0.8 * exact.max()


@pytest.mark.slow
def test_a_plan_to_tell_quarter_from_power_e_goes_to_a_bed_of_another_density(tmp_path):
    ds, _ = campaign(tmp_path, law="quarter", keep=("Dc",), seed=22)  # glass beds only
    fits = {
        m: fit(ds, m, method="laplace", chains=2, draws=400, seed=3) for m in ("quarter", "power-e")
    }
    p = plan(
        fits,
        "discriminate",
        budget=8,
        grains=["glass-90um", "zirconia-200um"],
        weights={"quarter": 0.5, "power-e": 0.5},
        seed=4,
    )
    assert (p.impacts.grain == "zirconia-200um").mean() >= 0.75, p.impacts
    glass = p.candidates[p.candidates.grain == "glass-90um"].score
    zirconia = p.candidates[p.candidates.grain == "zirconia-200um"].score
    assert zirconia.median() > 10 * max(glass.median(), 1e-3)
    assert np.all(np.diff(p.impacts.gain.values) > 0)  # every impact adds
    assert len({tuple(r) for r in p.impacts[["grain", "liquid", "D", "h"]].values}) == 8


@pytest.mark.slow
def test_the_plan_loads_as_a_campaign_design_inside_the_ranges_and_materials(tmp_path, capsys):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=23, name="lab")
    out = tmp_path / "plan.csv"
    argv = ["design", str(tmp_path / "lab"), "--goal", "discriminate", "--models", "sh,quarter"]
    argv += ["--budget", "6", "--liquids", "water,ethanol", "--grains", "glass-90um"]
    argv += ["--D", "2mm:3mm", "--h", "5cm:50cm", "--out", str(out)]
    assert cli.main(argv) == 0
    capsys.readouterr()
    planned = load_campaign(out)  # a design: no measurements yet
    assert planned.sizes["impact"] == 6
    assert set(planned.liquid.values) <= {"water", "ethanol"}
    assert set(planned.grain.values) == {"glass-90um"}
    assert np.all((planned.D.values >= 2e-3 - 1e-12) & (planned.D.values <= 3e-3 + 1e-12))
    assert np.all((planned.h.values >= 0.05 * 0.999) & (planned.h.values <= 0.5 * 1.001))
    header = [x for x in out.read_text().splitlines() if not x.startswith("#")][0]
    assert "h [mm]" in header  # the campaign's own unit for heights
    assert cli.main(argv) == 2 and "exists" in capsys.readouterr().err  # never overwritten
    bad = [*argv[:-2], "--h", "5cm", "--out", str(tmp_path / "p2.csv")]
    assert cli.main(bad) == 2 and "range" in capsys.readouterr().err
    assert not (tmp_path / "p2.csv").exists()


def test_write_plan_refuses_an_existing_file(tmp_path):
    target = tmp_path / "plan.csv"
    target.write_text("keep me")
    with pytest.raises(Exception, match="exists"):
        write_plan(None, target)
    assert target.read_text() == "keep me"
