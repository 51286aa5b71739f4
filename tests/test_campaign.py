"""Campaigns: reading users' tables, refusing bad ones clearly, NetCDF round trip."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from crater_infer import InputError, load_campaign
from crater_infer import physics as ph
from crater_infer.campaign import observables, open_dataset, save_dataset, summary
from crater_infer.cli import main

from .helpers import slipped

DATA = Path(__file__).resolve().parents[1] / "data"
GOOD = """liquid,grain,D [mm],E [uJ],Dc [mm],dc [mm],Dg [mm],morphology
water,glass-90um,3.1,6.5,7.9,1.6,4.1,ring
water,glass-90um,3.1,60,11.0,,,asymmetric
ethanol,glass-215um,2.6,12,8.4,1.7,,pellet
"""


def write(tmp_path, text, name="impacts.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems_of(tmp_path, text, name="impacts.csv"):
    path = write(tmp_path, text, name)
    with pytest.raises(InputError) as info:
        load_campaign(
            path
            if name == "impacts.csv" and not (tmp_path / "transitions.csv").exists()
            else tmp_path
        )
    return str(info.value)


def test_user_csv_in_mm_and_microjoule(tmp_path):
    ds = load_campaign(write(tmp_path, GOOD))
    assert ds.sizes["impact"] == 3
    np.testing.assert_allclose(ds.D.values, [3.1e-3, 3.1e-3, 2.6e-3])
    np.testing.assert_allclose(ds.E.values, [6.5e-6, 60e-6, 12e-6])
    np.testing.assert_allclose(ds.Dc.values, [7.9e-3, 11.0e-3, 8.4e-3])
    assert math.isnan(ds.dc.values[1]) and math.isnan(ds.Dg.values[2])
    assert list(ds.liquid.values) == ["water", "water", "ethanol"]
    assert ds.rho.values[2] == pytest.approx(789.5) and ds.d_grain.values[2] == pytest.approx(
        215e-6
    )
    assert ds.D.attrs["units"] == "m" and ds.E.attrs["units"] == "J"
    # the velocity is the one of that energy
    assert ds.U.values[0] == pytest.approx(float(ph.velocity_from_energy(6.5e-6, 3.1e-3, 998.2)))
    assert observables(ds) == ["Dc", "dc", "Dg", "morphology"]
    assert "3 impacts" in summary(ds)


def test_heights_and_velocities_convert_with_drag(tmp_path):
    ds = load_campaign(
        write(
            tmp_path,
            "liquid,grain,D [mm],h [cm],U [m/s]\n"
            "water,glass-90um,3.1,50,\nwater,glass-90um,3.1,,2.0\n",
        )
    )
    U = float(ph.velocity_from_height(0.5, 3.1e-3, 998.2))
    assert ds.U.values[0] == pytest.approx(U, rel=1e-12)
    assert ds.h.values[0] == pytest.approx(0.5)
    assert ds.E.values[1] == pytest.approx(float(ph.impact_energy(2.0, 3.1e-3, 998.2)))
    assert list(ds.energy_from.values) == ["h", "U"]


def test_netcdf_round_trip(tmp_path):
    ds = load_campaign(DATA / "zhao2015-design")
    save_dataset(ds, tmp_path / "c.nc")
    back = open_dataset(tmp_path / "c.nc")
    xr.testing.assert_identical(ds, back)
    assert back.attrs["synthetic"] == 1


def test_unknown_liquid_with_its_properties_in_the_row(tmp_path):
    ds = load_campaign(
        write(
            tmp_path,
            "liquid,grain,D [mm],E [J],rho,sigma [mN/m],eta [mPa s],Dc [mm]\n"
            "honey,glass-90um,3,1e-5,1400,60,5000,7\n",
        )
    )
    assert ds.eta.values[0] == pytest.approx(5.0) and ds.sigma.values[0] == pytest.approx(0.06)


def test_row_override_of_registry_property(tmp_path):
    ds = load_campaign(
        write(
            tmp_path,
            "liquid,grain,D [mm],E [J],phi\n"
            "water,glass-90um,3,1e-5,0.58\nwater,glass-90um,3,1e-5,\n",
        )
    )
    np.testing.assert_allclose(ds.phi.values, [0.58, 0.60])
    assert "phi from the row" in ds.grain_source.values[0]


def test_materials_csv_defines_new_grains(tmp_path):
    write(
        tmp_path,
        "kind,name,d_grain [um],rho_grain [g/cm^3],phi,source\n"
        "grain,basalt-300um,300,2.9,0.55,lab sieve\n",
        "materials.csv",
    )
    write(tmp_path, "liquid,grain,D [mm],E [J],Dc [mm]\nwater,basalt-300um,3,1e-5,7\n")
    ds = load_campaign(tmp_path)
    assert ds.d_grain.values[0] == pytest.approx(300e-6) and ds.rho_grain.values[
        0
    ] == pytest.approx(2900)
    assert ds.grain_source.values[0] == "lab sieve"


def test_campaign_toml_metadata_and_priors(tmp_path):
    write(tmp_path, GOOD)
    write(
        tmp_path,
        'title = "my sand"\nwho = "lab"\n[priors]\n'
        'beta = {dist = "normal", loc = 0.17, scale = 0.02}\n',
        "campaign.toml",
    )
    ds = load_campaign(tmp_path)
    assert ds.attrs["title"] == "my sand" and '"beta"' in ds.attrs["priors"]


def test_transitions_attach(tmp_path):
    write(tmp_path, GOOD)
    write(tmp_path, "liquid,grain,D [mm],Estar [uJ]\nwater,glass-90um,3.1,52\n", "transitions.csv")
    ds = load_campaign(tmp_path)
    assert ds.Estar.values[0] == pytest.approx(52e-6) and "Estar" in observables(ds)


# ---- bad input: one message naming file, row, column, what and how to fix ------------------


@pytest.mark.parametrize(
    "text, row, column, what",
    [
        ("liquid,D [mm],E [J]\nwater,3,1e-5\n", 1, "grain", "missing column"),
        ("liquid,grain,E [J]\nwater,glass-90um,1e-5\n", 1, "D", "missing column"),
        ("liquid,grain,D [mm]\nwater,glass-90um,3\n", 1, "E", "missing column"),
        (
            "liquid,grain,D [mm],E [J]\nwatter,glass-90um,3,1e-5\n",
            2,
            "liquid",
            "unknown liquid 'watter' (did you mean water",
        ),
        (
            "liquid,grain,D [mm],E [J]\nwater,glass-9um,3,1e-5\n",
            2,
            "grain",
            "did you mean glass-90um",
        ),
        (
            "liquid,grain,D [mm],E [J]\nwater,glass-90um,three,1e-5\n",
            2,
            "D",
            "text in a numeric column",
        ),
        ("liquid,grain,D [mm],E [J]\nwater,glass-90um,0,1e-5\n", 2, "D", "must be positive"),
        ("liquid,grain,D [mm],E [J]\nwater,glass-90um,-3,1e-5\n", 2, "D", "must be positive"),
        ("liquid,grain,D [mm],E [J]\nwater,glass-90um,nan,1e-5\n", 2, "D", "not a finite number"),
        ("liquid,grain,D [mm],E [J]\nwater,glass-90um,3,inf\n", 2, "E", "not a finite number"),
        ("liquid,grain,D [mm],h [m]\nwater,glass-90um,3,-0.5\n", 2, "h", "must be positive"),
        ("liquid,grain,D [mm],E [J],h [m]\nwater,glass-90um,3,,\n", 2, "E/h", "none of E, U, h"),
        (
            "liquid,grain,D [mm],E [J],h [m]\nwater,glass-90um,3,1e-5,0.5\n",
            2,
            "E/h",
            "both E and h are given",
        ),
        ("liquid,grain,D [s],E [J]\nwater,glass-90um,3,1e-5\n", 1, "D [s]", "not a unit of length"),
        (
            "liquid,grain,D [mm],E [m]\nwater,glass-90um,3,1e-5\n",
            1,
            "E [m]",
            "not a unit of energy",
        ),
        (
            "liquid,grain,D,E [J]\nwater,glass-90um,3.1,1e-5\n",
            2,
            "D",
            "3.1 means 3.1 m, implausible for D (the drop diameter: 1e-05 to 0.05 m), almost "
            "surely a unit slip; if the column is in mm, write its header as 'D [mm]'",
        ),
        (
            "liquid,grain,D [mm],E\nwater,glass-90um,3.1,65\n",
            2,
            "E",
            "write its header as 'E [uJ]'",
        ),
        (
            "liquid,grain,D [mm],D [mm],E [J]\nwater,glass-90um,3,3,1e-5\n",
            1,
            "D [mm]",
            "duplicated header",
        ),
        (
            "liquid,grain,D [mm],E [J],Dc [mm],dc [mm]\nwater,glass-90um,3,1e-5,7,8\n",
            2,
            "dc",
            "larger than its diameter",
        ),
        (
            "liquid,grain,D [mm],E [J],morphology\nwater,glass-90um,3,1e-5,rings\n",
            2,
            "morphology",
            "did you mean ring",
        ),
        (
            "liquid,grain,D [mm],E [J],Dcc [mm]\nwater,glass-90um,3,1e-5,7\n",
            1,
            "Dcc [mm]",
            "unknown column (did you mean Dc",
        ),
        (
            "liquid,grain,D [mm],E [J]\nwater,glass-90um,3\n",
            2,
            None,
            "has 3 fields but the header has 4",
        ),
    ],
)
def test_bad_impacts(tmp_path, text, row, column, what):
    message = problems_of(tmp_path, text)
    expected = f"{tmp_path / 'impacts.csv'}, row {row}" + (f", column {column!r}" if column else "")
    assert expected in message
    assert what in message


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_empty_file(tmp_path, text):
    assert "is empty" in problems_of(tmp_path, text)


def test_all_problems_of_a_file_at_once(tmp_path):
    message = problems_of(
        tmp_path,
        "liquid,grain,D [mm],E [J]\nwatr,glass-90um,3,1e-5\n"
        "water,glass-90um,-1,1e-5\nwater,glass-90um,3,x\n",
    )
    assert message.startswith("3 problems in")
    assert "row 2" in message and "row 3" in message and "row 4" in message


@pytest.mark.parametrize(
    "text, column, what",
    [
        (
            "liquid,grain,D [mm],Estar [J]\nmethanol,glass-90um,3.1,5e-5\n",
            "liquid",
            "no impacts of methanol on glass-90um",
        ),
        (
            "liquid,grain,D [mm],Estar [J]\nwater,glass-90um,4.6,5e-5\n",
            "D",
            "no impacts of water on glass-90um with D = 4.6 mm",
        ),
    ],
)
def test_transition_without_impacts(tmp_path, text, column, what):
    write(tmp_path, GOOD)
    path = write(tmp_path, text, "transitions.csv")
    with pytest.raises(InputError) as info:
        load_campaign(tmp_path)
    assert f"{path}, row 2, column {column!r}" in str(info.value) and what in str(info.value)


def test_cli_validate_bad_input_exits_2_without_traceback(tmp_path, capsys):
    write(tmp_path, "liquid,grain,D,E [J]\nwater,glass-90um,3.1,1e-5\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["validate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "write its header as 'D [mm]'" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


SHIPPED = ["zhao2015-design", "quarter-demo", "spreading-demo", "examples/lab-campaign"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_campaigns_validate_and_say_synthetic(name, capsys):
    assert main(["validate", str(DATA / name)]) == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "(synthetic)" in out and "observables: Dc" in out
    assert "typo" not in captured.out + captured.err  # no clean value is called an outlier
    ds = load_campaign(DATA / name)
    assert "SYNTHETIC" in ds.attrs["notes"]


def test_zhao2015_design_is_like_the_paper():
    ds = load_campaign(DATA / "zhao2015-design")
    assert len(set(ds.liquid.values)) == 9 and len(set(ds.grain.values)) == 7
    assert 450 <= ds.sizes["impact"] <= 550
    assert ds.D.values.min() == pytest.approx(1.4e-3) and ds.D.values.max() == pytest.approx(4.6e-3)
    assert ds.E.values.min() < 1e-7 and ds.E.values.max() > 1e-3


def test_a_whole_column_in_the_wrong_unit_is_one_problem_not_one_a_row(tmp_path):
    rows = "".join(f"water,glass-90um,{2 + i / 10},1e-5\n" for i in range(40))
    path = tmp_path / "c.csv"
    path.write_text("liquid,grain,D,E [J]\n" + rows)
    with pytest.raises(InputError) as err:
        load_campaign(path)
    text = str(err.value)
    assert text.count("\n") == 0  # one line
    assert "rows 2 to 41, column 'D': 40 values from 2 to 5.9 m" in text
    assert "write its header as 'D [mm]'" in text


def test_the_unit_memo_is_pints_answer_and_other_units_are_pints_to_read():
    from crater_infer.campaign import units
    from crater_infer.campaign.unit_table import FACTORS

    assert len(FACTORS) > 30
    for (unit, kind), factor in FACTORS.items():
        assert factor == units.pint_factor(unit, kind, "unit"), (unit, kind)
    assert ("furlong", "length") not in FACTORS
    assert units.unit_factor("furlong", "length", "unit") == pytest.approx(201.168)
    with pytest.raises(InputError, match="not a unit of length"):
        units.unit_factor("mPa s", "length", "unit")


def test_a_slipped_decimal_point_is_named_by_row_against_the_campaign_itself(tmp_path, capsys):
    folder = slipped(tmp_path, 7, "Dc [mm]", "112.0")  # 11.20 (the true crater is 8.9 mm)
    assert main(["validate", str(folder)]) == 0  # a warning, not an error: it may be real
    err = "".join(capsys.readouterr())
    assert f"{folder / 'impacts.csv'}, row 7, column 'Dc': 112.0 mm gives D_c/D = 36" in err
    assert "a typo, such as a slipped decimal point?" in err and err.count("typo") == 1


def test_a_slipped_depth_is_named_and_not_blamed_on_its_neighbours(tmp_path, capsys):
    folder = slipped(tmp_path, 2, "dc [mm]", "0.1026")  # 1.026
    main(["validate", str(folder)])
    err = "".join(capsys.readouterr())
    assert "row 2, column 'dc': 0.1026 mm gives d_c/D" in err and err.count("typo") == 1


def test_a_value_past_the_range_with_its_unit_stated_is_called_a_typo_not_a_unit_slip(tmp_path):
    folder = slipped(tmp_path, 9, "Dc [mm]", "896")  # 8.96
    with pytest.raises(InputError) as err:
        load_campaign(folder)
    text = str(err.value)
    assert "row 9, column 'Dc': 896 means 0.896 m" in text and "slipped decimal point" in text
    assert "header" not in text  # the header already says mm


def test_a_measured_transition_far_from_the_others_is_named(tmp_path):
    folder = tmp_path / "zhao"
    shutil.copytree(DATA / "zhao2015-design", folder)
    path = folder / "transitions.csv"
    lines = path.read_text().splitlines()
    cells = lines[4].split(",")
    cells[3] = str(float(cells[3]) * 10)
    lines[4] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    warnings = json.loads(load_campaign(folder).attrs["warnings"])
    named = [w for w in warnings if "column 'Estar'" in w]
    assert len(named) == 1 and named[0].startswith(f"{path}, row 5, column 'Estar'")


def test_init_writes_a_campaign_to_fill_that_validate_accepts_once_filled(tmp_path, capsys):
    folder = tmp_path / "my-lab"
    assert main(["init", str(folder)]) == 0
    assert sorted(p.name for p in folder.iterdir()) == [
        "README.md", "campaign.toml", "impacts.csv", "materials.csv"
    ]  # fmt: skip
    assert "| `Dc [mm]` | the crater diameter" in (folder / "README.md").read_text()
    capsys.readouterr()
    assert main(["validate", str(folder)]) == 2  # no impacts yet: said so
    assert "has a header but no data rows" in capsys.readouterr().err
    table = folder / "impacts.csv"
    table.write_text(table.read_text().replace("# an example row (delete it, or the #): ", ""))
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "1 impacts" in out and "observables: Dc (1), dc (1), morphology (1)" in out
    before = table.read_text()
    assert main(["init", str(folder)]) == 2  # never over a folder, filled or not
    assert "never replaces one" in capsys.readouterr().err and table.read_text() == before
