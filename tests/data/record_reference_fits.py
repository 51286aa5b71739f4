"""Record tests/data/reference_fits.json again (run from the repository's root):
``python tests/data/record_reference_fits.py "why"``. Prints each mean's move in sds."""

import json
import sys
from pathlib import Path

import numpy as np

from crater_infer.inference import fit

PATH = Path(__file__).with_name("reference_fits.json")


def main(why: str):
    ref = json.loads(PATH.read_text())
    for case, entry in ref.items():
        if case.startswith("_"):
            continue
        kwargs = dict(entry["kwargs"], pool=tuple(entry["kwargs"].get("pool", ())))
        result = fit(**kwargs)
        post = result.datatree.posterior
        names = list(entry["mean"])
        new = {
            "mean": {n: float(post[n].mean()) for n in names},
            "sd": {n: float(post[n].std()) for n in names},
            "first_draw": {n: float(post[n].values[0, 0]) for n in names},
        }
        moved = max(abs(new["mean"][n] - entry["mean"][n]) / entry["sd"][n] for n in names)
        print(f"{case}: means moved by at most {moved:.3f} sd")
        ll = sum(float(result.datatree.log_likelihood[b].sum()) for b in result.spec.observables)
        entry.update(new, ll_sum=ll)
    ref["_about"] = ref["_about"].rstrip() + " " + why
    PATH.write_text(json.dumps(ref, indent=2) + "\n")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main(sys.argv[1])
