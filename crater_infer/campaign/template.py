"""``crater-infer init DIR``: a campaign folder to fill in.

The folder holds ``impacts.csv`` (the headers, with the units a lab writes, and one
commented example row), ``campaign.toml`` (who, when, notes; a commented prior),
``materials.csv`` (one example liquid, its values typical and to be replaced) and a
``README.md`` of the columns, written from the package's own schema. Once a row of
impacts is filled in, ``crater-infer validate DIR`` accepts it as it stands.
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

from ..errors import InputError
from .schema import MEANINGS

IMPACTS = (
    (
        "liquid",
        "",
        "a liquid of the registry (crater-infer validate lists them) or of materials.csv",
    ),
    ("grain", "", "a bed of the registry or of materials.csv"),
    ("session", "", "a label of your own (also run, operator, ...): --pool session pools by it"),
    ("D", "mm", MEANINGS["D"]),
    ("D_err", "mm", "its measurement error (used by fit --eiv)"),
    ("h", "cm", f"{MEANINGS['h']} (or give E [J] or U [m/s] instead, one per row)"),
    ("h_err", "cm", "its error (used by fit --eiv)"),
    ("Dc", "mm", MEANINGS["Dc"]),
    ("Dc_err", "mm", "its measurement error (the profilometer's resolution, say)"),
    ("dc", "mm", MEANINGS["dc"]),
    ("dc_err", "mm", "its measurement error"),
    ("Dg", "mm", MEANINGS["Dg"]),
    ("Dg_err", "mm", "its measurement error"),
    ("morphology", "", "ring, pellet, asymmetric or splash (empty where not labelled)"),
    ("notes", "", "anything else: a column the package does not read is kept as a label"),
)
EXAMPLE = "water,glass-90um,s1,3.10,0.03,50,0.5,11.2,0.05,2.10,0.01,,,asymmetric,first drop"

TOML = """\
title = {title}
who = ""    # the lab and the people who measured
when = ""   # the dates of the sessions
notes = ""  # the set-up: the camera, the profilometer, how the beds were prepared
synthetic = false

# A constant's prior, where the lab knows more than the package's defaults, e.g.
# [priors]
# beta = {{dist = "normal", loc = 0.17, scale = 0.02}}
"""

MATERIALS = """\
# Liquids and beds the registry does not have (crater-infer validate names the registry's).
# The row below is an example with typical values: replace them with your supplier's, or
# delete the row (and this file) if the registry has all of yours.
kind,name,rho [kg/m^3],sigma [mN/m],eta [mPa s],d_grain [um],rho_grain [kg/m^3],phi,source
liquid,silicone-oil-10cst,935,20.1,9.35,,,,"typical 10 cSt silicone oil, not checked"
"""


def _readme(title: str) -> str:
    rows = "\n".join(
        f"| `{name}{f' [{unit}]' if unit else ''}` | {meaning} |" for name, unit, meaning in IMPACTS
    )
    return f"""# {title}

A crater-infer campaign: fill in `impacts.csv`, one row per impact, then check it with
`crater-infer validate .` and fit it with `crater-infer fit .`.

## impacts.csv

Units go in the headers; write another unit if you measured in one (`D [um]`, `h [m]`,
`E [uJ]`). Leave a cell empty where it was not measured; delete a column you never measure.
Lines starting with `#` are not read.

| column | what |
|---|---|
{rows}

## transitions.csv (if you measure E*)

One row per liquid, bed and drop size: `liquid,grain,D [mm],Estar [J]` (and `Estar_err [J]`).

## materials.csv

Liquids (`rho`, `sigma`, `eta`) and beds (`d_grain`, `rho_grain`, `phi`) of your own; a row
of impacts.csv may also give them in its own columns.

## campaign.toml

Who measured, when, notes on the set-up, and priors the lab knows better than the defaults.
"""


NAME_MAX = 255  # bytes of one file or folder name (Linux, macOS, Windows)


def write_template(folder) -> Path:
    """Write a campaign folder to fill in at ``folder``, which must not exist (nothing
    there is ever replaced: once filled, it holds the lab's measurements)."""
    folder = Path(folder)
    if os.path.lexists(folder):
        raise InputError(
            f"{folder} exists; crater-infer init writes a new folder and never replaces one: "
            "choose another name"
        )
    if not folder.parent.is_dir():
        if os.path.lexists(folder.parent):
            raise InputError(f"{folder.parent} is not a folder; give a folder to write into")
        raise InputError(f"{folder.parent} does not exist; create the folder first")
    header = ",".join(f"{n} [{u}]" if u else n for n, u, _ in IMPACTS)
    impacts = (
        "# One row per impact, below the headers (their units are in the brackets).\n"
        f"{header}\n# an example row (delete it, or the #): {EXAMPLE}\n"
    )
    if len(os.fsencode(folder.name)) > NAME_MAX:
        raise InputError(
            f"{folder.name[:40]}...: a folder name of {len(os.fsencode(folder.name))} bytes; "
            f"at most {NAME_MAX} fit in a file system's name: choose a shorter one"
        )
    # the title a TOML basic string (quotes, backslashes and line breaks escaped, as JSON
    # escapes them), the README's heading one line
    title = json.dumps(folder.name, ensure_ascii=False)
    tmp = None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".crater-infer-init.", dir=folder.parent))
        (tmp / "impacts.csv").write_text(impacts, encoding="utf-8")
        (tmp / "campaign.toml").write_text(TOML.format(title=title), encoding="utf-8")
        (tmp / "materials.csv").write_text(MATERIALS, encoding="utf-8")
        heading = " ".join(folder.name.split())
        (tmp / "README.md").write_text(_readme(heading), encoding="utf-8")
        tmp.chmod(0o755)
        os.rename(tmp, folder)  # atomic: the whole folder or nothing
    except OSError as err:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"{folder}: cannot be written ({err.strerror})") from None
    return folder
