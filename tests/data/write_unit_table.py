"""Write crater_infer/campaign/unit_table.py: pint's factors for the units campaigns use.

    python -m tests.data.write_unit_table

The table is a memo of pint's answers (``units.pint_factor``), so that reading a campaign
whose headers use these units needs neither pint's import nor its registry;
``tests/test_campaign.py`` holds every entry to pint's answer.
"""

import json
from pathlib import Path

from crater_infer.campaign import units

COMMON = {
    "length": ("m", "cm", "mm", "um", "µm", "μm", "nm", "km", "in", "inch", "ft"),
    "energy": ("J", "mJ", "uJ", "µJ", "μJ", "nJ", "kJ", "erg"),
    "velocity": ("m/s", "cm/s", "mm/s", "km/h", "m s^-1", "m*s^-1"),
    "density": ("kg/m^3", "kg/m3", "kg m^-3", "g/cm^3", "g/cm3", "g/mL", "g/ml", "kg/L"),
    "surface tension": ("N/m", "mN/m", "dyn/cm", "mN m^-1"),
    "viscosity": ("Pa s", "Pa*s", "Pa.s", "mPa s", "mPa*s", "mPa.s", "cP", "cp", "P", "poise"),
    "dimensionless": ("1",),
}
TARGET = Path(units.__file__).with_name("unit_table.py")


def main():
    rows = []
    for kind, names in COMMON.items():
        for unit in names:
            try:
                factor = units.pint_factor(unit, kind, "unit")
            except Exception:  # noqa: BLE001  (a spelling pint does not read: left to pint)
                continue
            rows.append(
                f"    ({json.dumps(unit, ensure_ascii=False)}, {json.dumps(kind)}): {factor!r},"
            )
    TARGET.write_text(
        '"""pint\'s factors to SI of the units campaigns commonly use (a memo: see\n'
        "``units.unit_factor``). Written by ``python -m tests.data.write_unit_table``;\n"
        'tests/test_campaign.py holds every entry to pint\'s answer."""\n\n'
        "FACTORS = {\n" + "\n".join(rows) + "\n}\n"
    )
    print(f"wrote {TARGET} ({len(rows)} units)")


if __name__ == "__main__":
    main()
