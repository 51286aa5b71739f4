"""A lab's own liquids and beds (its campaign's ``materials.csv``) past the fit: the fit
carries them, and predict, design and the Python API use them."""

import json

import numpy as np
import pytest

import crater_infer as ci
from crater_infer.errors import InputError

from .helpers import OWN_MATERIALS, one_line, own_lab, run_cli


@pytest.fixture(scope="module")
def lab_fit(tmp_path_factory):
    """The own-materials campaign, its Laplace fit of sh and the fit saved."""
    tmp = tmp_path_factory.mktemp("own_lab")
    folder, _ = own_lab(tmp)
    result = ci.fit(folder, "sh", method="laplace", draws=1000)
    result.save(tmp / "sh.nc")
    return folder, result, tmp / "sh.nc"


def test_the_fit_carries_the_campaigns_materials(lab_fit):
    _, result, path = lab_fit
    carried = json.loads(ci.load_fit(path).attrs["campaign_materials"])
    for kind in ("liquid", "grain"):
        for name, entry in OWN_MATERIALS[kind].items():
            assert carried[kind][name] == entry


def test_predict_one_impact_on_the_labs_own_bed(lab_fit, capsys):
    _, result, path = lab_fit
    argv = ["predict", "--fit", path, "--liquid", "silicone-oil-5cSt", "--grain", "glass-250um"]
    status, out, err = run_cli(capsys, [*argv, "--D", "3mm", "--h", "20cm", "--json"])
    assert status == 0, err
    got = json.loads(out)
    # the same impact through the Python API, on the same materials, by the same draws
    oil = ci.get_liquid("silicone-oil-5cSt", OWN_MATERIALS["liquid"])
    bed = ci.get_grain("glass-250um", OWN_MATERIALS["grain"])
    assert (oil.rho, bed.d_grain) == (913.0, 250e-6)
    from crater_infer.workflows.predict_table import one_impact

    api = result.predict(one_impact(oil, bed, 3e-3, h=0.2))
    # the law's curve (its posterior median, 4000 draws: Monte Carlo error well under 0.2%)
    assert got["impacts"][0]["Dc"]["curve_median"] == pytest.approx(
        float(api.summary["Dc_curve_median"][0]) * 1e3, rel=2e-3
    )


def test_predict_a_plan_folder_with_its_own_materials(lab_fit, tmp_path, capsys):
    _, _, path = lab_fit
    plan = tmp_path / "plan"
    plan.mkdir()
    (plan / "impacts.csv").write_text(
        "liquid,grain,D [mm],h [cm]\n"
        "silicone-oil-5cSt,glass-100um,3,10\nlab-oil,sand-300um,2.5,50\n"
    )
    (plan / "materials.csv").write_text(
        "kind,name,rho [kg/m^3],sigma [N/m],eta [Pa s],source\n"
        "liquid,lab-oil,900,0.02,0.005,bottle\n"
    )
    out = tmp_path / "pred.csv"
    status, _, err = run_cli(capsys, ["predict", "--fit", path, "--impacts", plan, "--out", out])
    assert status == 0, err
    lines = out.read_text().splitlines()
    assert lines[1].startswith("liquid,grain,D [mm],h [cm],Dc_median [mm]")
    rows = [line.split(",") for line in lines[2:]]
    assert [r[0] for r in rows] == ["silicone-oil-5cSt", "lab-oil"]
    assert all(np.isfinite(float(r[4])) for r in rows)


def test_a_material_defined_again_with_other_values_is_refused_naming_both(
    lab_fit, tmp_path, capsys
):
    _, _, path = lab_fit
    plan = tmp_path / "plan"
    plan.mkdir()
    (plan / "impacts.csv").write_text("liquid,grain,D [mm],h [cm]\ntap-water,glass-100um,3,10\n")
    (plan / "materials.csv").write_text(
        "kind,name,d_grain [m],rho_grain [kg/m^3],phi,source\n"
        "grain,glass-100um,0.00012,2500,0.6,x\n"
    )
    out = tmp_path / "pred.csv"
    status, _, err = run_cli(capsys, ["predict", "--fit", path, "--impacts", plan, "--out", out])
    assert status == 2
    one_line(err, "glass-100um", str(path), "materials.csv", "d_grain")
    assert not out.exists()


def test_design_checks_the_beds_before_fitting_and_plans_on_the_labs_own(lab_fit, capsys):
    folder, result, _ = lab_fit
    status, _, err = run_cli(
        capsys, ["design", folder, "--grains", "glass-101um", "--out", folder.parent / "p.csv"]
    )
    assert status == 2
    one_line(err, "glass-101um", "did you mean glass-100um")
    from crater_infer.workflows import design

    other = ci.fit(folder, "quarter", method="laplace", observables=("Dc",))
    own = ci.fit(folder, "sh", method="laplace", observables=("Dc",))
    plan = design.plan({"sh": own, "quarter": other}, budget=3, weights={"sh": 0.5, "quarter": 0.5})
    assert set(plan.impacts.grain) <= set(OWN_MATERIALS["grain"])
    assert set(plan.impacts.liquid) <= set(OWN_MATERIALS["liquid"])


def test_fit_observables_on_the_command_line(lab_fit, capsys):
    folder, _, _ = lab_fit
    status, out, err = run_cli(
        capsys, ["fit", folder, "--observables", "Dc", "--method", "laplace", "--json"]
    )
    assert status in (0, 3), err
    assert json.loads(out)["observables"] == ["Dc"]


def test_a_tampered_material_in_a_fit_file_is_refused(lab_fit, tmp_path):
    import xarray as xr

    _, _, path = lab_fit
    dt = xr.open_datatree(path).load()
    materials = json.loads(dt.attrs["campaign_materials"])
    materials["grain"]["glass-100um"]["phi"] = 7.0
    dt.attrs["campaign_materials"] = json.dumps(materials)
    bad = tmp_path / "bad.nc"
    dt.to_netcdf(bad)
    with pytest.raises(InputError, match="glass-100um.*phi"):
        ci.load_fit(bad)


def test_the_intervals_of_200_new_impacts_on_the_labs_beds_cover_them(tmp_path):
    # fitted by NUTS on the lab campaign, predicted at 200 new impacts on the lab's own
    # liquids and beds (each drop its own size, heights from 3 cm to 1 m), simulated from
    # the same truth with new noise. The share inside the 94% intervals is binomial about
    # 0.94 (sd 0.017): 0.87 to 0.995 fails less than once in 10,000 draws; inside the 50%
    # ones, about 0.5 (sd 0.035): 0.36 to 0.64 is 4 sd either side
    import pandas as pd

    from crater_infer.campaign import load_campaign
    from crater_infer.campaign.simulate import simulate, write_campaign

    folder, truth = own_lab(tmp_path)
    result = ci.fit(folder, "sh", sensitivity=False)
    assert result.diagnostics.divergences == 0
    rng = np.random.Generator(np.random.PCG64(2026))
    n = 200
    design = pd.DataFrame(
        {
            "liquid": rng.choice(list(OWN_MATERIALS["liquid"]), n),
            "grain": rng.choice(list(OWN_MATERIALS["grain"]), n),
            "run": "",
            "D": rng.choice([2.2e-3, 3.0e-3, 3.8e-3], n) * np.exp(rng.normal(0, 0.02, n)),
            "h": np.exp(rng.uniform(np.log(0.03), np.log(1.0), n)),
        }
    )
    impacts, _, _ = simulate(
        "sh", truth, design=design, seed=77, noise={"h_rel": 0.01}, materials=OWN_MATERIALS
    )
    write_campaign(tmp_path / "new", impacts, None, {"title": "new"}, materials=OWN_MATERIALS)
    new = load_campaign(tmp_path / "new")
    for level, lo, hi in ((0.94, 0.87, 0.995), (0.50, 0.36, 0.64)):
        got = result.predict(new, level=level).summary
        y = new["Dc"].values
        inside = (y >= got["Dc_low"]) & (y <= got["Dc_high"])
        assert y.size == n and lo <= inside.mean() <= hi, (level, inside.mean())


def test_the_fit_names_the_drop_size_of_a_row_whose_d_slipped(tmp_path):
    # row 41's D written in cm under the mm header: its D_c is wild against the law, and
    # the fit names D as the cell to correct (as validate does), not D_c
    folder, _ = own_lab(tmp_path)
    path = folder / "impacts.csv"
    lines = path.read_text().splitlines()
    cells = lines[40].split(",")
    cells[3] = f"{float(cells[3]) / 10:.3g}"
    lines[40] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    result = ci.fit(folder, "sh", method="laplace", draws=400)
    wild = [w for w in result.diagnostics.warnings if "row 41:" in str(w)]
    assert wild and all("correct D, not" in str(w) for w in wild), wild
