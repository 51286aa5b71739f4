"""Write data/examples/lab-campaign/: a synthetic campaign laid out as a lab keeps one.

    python -m tests.data.write_lab_campaign

Simulated from the sh law (C 1.65, beta 0.165, the paper's other constants), seed 104:
three liquids on three beds, each drop its own measured D (with D_err), heights in cm
(with h_err), crater depths on 30 rows only, morphology labelled on 28 rows, a session and
a notes column, and three measured E* taken at the first splash (3 times the jamming
energy the law describes), so that the E* part misfits under every law by design. The
campaign is not a measurement and says so in its campaign.toml.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import tomli_w

from crater_infer.campaign.simulate import simulate

TARGET = Path(__file__).resolve().parents[2] / "data" / "examples" / "lab-campaign"
TRUTH = {"C": 1.65, "beta": 0.165}
SEED = 104
LIQUIDS = ("water", "glycerol-50wt", "ethanol")
GRAINS = ("glass-90um", "glass-215um", "glass-427um")
SIZES = (2.1e-3, 3.1e-3, 4.0e-3)  # nominal drop diameters [m]
HEIGHTS = (0.05, 0.15, 0.5, 1.5)  # release heights [m]
SPLASH_FACTOR = 3.0  # the lab's E* (first splash) over the law's jamming energy
NOTES = {3: "drop wobbled", 17: "bed re-levelled", 40: "second camera", 77: "humid day"}


def design(rng) -> pd.DataFrame:
    rows = []
    for liquid in LIQUIDS:
        for grain in GRAINS:
            for D in SIZES:
                for h in HEIGHTS:
                    rows.append((liquid, grain, "", D * np.exp(rng.normal(0, 0.03)), h))
    t = pd.DataFrame(rows, columns=["liquid", "grain", "run", "D", "h"])
    t = t.drop(rng.choice(len(t), 4, replace=False)).reset_index(drop=True)  # 104 impacts
    t["D"] = np.round(t.D * 1e5) / 1e5  # as the lab's camera reads it, to 0.01 mm
    return t


def main():
    rng = np.random.Generator(np.random.PCG64(SEED))
    t = design(rng)
    noise = {"h_rel": 0.01}
    impacts, transitions, truth = simulate("sh", TRUTH, design=t, seed=SEED, noise=noise)
    n = len(impacts)
    session = np.array(["s1", "s2", "s3"])[np.arange(n) * 3 // n]
    keep_dc = rng.choice(np.flatnonzero(impacts.dc.notna()), 30, replace=False)
    keep_label = rng.choice(n, 28, replace=False)
    out = pd.DataFrame(
        {
            "liquid": impacts.liquid,
            "grain": impacts.grain,
            "session": session,
            "D [mm]": (impacts.D * 1e3).round(2),
            "D_err [mm]": 0.03,
            "h [cm]": (impacts.h * 1e2).round(1),
            "h_err [cm]": (impacts.h_err * 1e2).round(2),
            "Dc [mm]": (impacts.Dc * 1e3).round(2),
            "Dc_err [mm]": 0.05,
            "dc [mm]": np.where(
                np.isin(np.arange(n), keep_dc), (impacts.dc * 1e3).round(3), np.nan
            ),
            "Dg [mm]": (impacts.Dg * 1e3).round(2),
            "morphology": np.where(np.isin(np.arange(n), keep_label), impacts.morphology, ""),
            "notes": [NOTES.get(i, "") for i in range(n)],
        }
    )
    # Three measured E*, at the drops of three impacts, taken at the first splash.
    picks = rng.choice(len(transitions), 3, replace=False)
    measured = transitions.iloc[np.sort(picks)]
    estar = pd.DataFrame(
        {
            "liquid": measured.liquid.to_numpy(),
            "grain": measured.grain.to_numpy(),
            "D [mm]": (measured.D.to_numpy() * 1e3).round(2),
            "Estar [J]": [float(f"{v:.3g}") for v in SPLASH_FACTOR * measured.Estar],
        }
    )
    truth["splash_factor"] = SPLASH_FACTOR
    meta = {
        "title": "lab-campaign: a synthetic campaign laid out as a lab keeps one",
        "who": "crater-infer (tests/data/write_lab_campaign.py)",
        "when": "",
        "synthetic": True,
        "notes": (
            "SYNTHETIC: simulated from the sh law (C 1.65, beta 0.165); not measurements. "
            "Each drop has its own D; heights in cm; depths on 30 rows, morphology on 28. "
            "The three E* of transitions.csv were taken at the first splash, 3 times the "
            "jamming energy the laws describe: the E* part misfits by design."
        ),
        "truth": truth,
    }
    TARGET.mkdir(parents=True, exist_ok=True)
    text = out.to_csv(index=False, float_format="%.10g", lineterminator="\n")
    (TARGET / "impacts.csv").write_text(text, encoding="utf-8")
    text = estar.to_csv(index=False, float_format="%.10g", lineterminator="\n")
    (TARGET / "transitions.csv").write_text(text, encoding="utf-8")
    (TARGET / "campaign.toml").write_text(tomli_w.dumps(meta), encoding="utf-8")
    print(f"wrote {TARGET} ({n} impacts, {len(estar)} measured E*)")


if __name__ == "__main__":
    main()
