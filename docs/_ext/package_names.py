"""Write ``api/top.md``: the names ``import crater_infer as ci`` gives, each with the first
sentence of its docstring and a link to where it is documented (made at every build, so
the page follows the package)."""

import inspect
import re
from pathlib import Path

import crater_infer as ci

GROUPS = {
    "Campaigns": [
        "load_campaign",
        "simulate",
        "simulate_campaign",
        "predict_impact",
        "get_liquid",
        "get_grain",
        "Liquid",
        "Grain",
        "load_laws",
    ],
    "Fitting, comparing, predicting": [
        "fit",
        "load_fit",
        "FitResult",
        "compare",
        "Comparison",
        "predict",
        "Prediction",
        "write_report",
        "calibrate",
        "fit_many",
    ],
    "Your own laws and observables": [
        "register_law",
        "unregister_law",
        "register_observable",
        "unregister_observable",
        "Impact",
    ],
    "Settings and errors": [
        "enable_compilation_cache",
        "disable_compilation_cache",
        "enable_x64",
        "InputError",
    ],
}
ROLE = re.compile(r":(?:class|func|meth|data|mod):`~?([^`]+)`")


def first_sentence(obj) -> str:
    text = (inspect.getdoc(obj) or "").split("\n\n")[0].replace("\n", " ")
    text = ROLE.sub(r"`\1`", text).replace("``", "`").replace("|", "/")
    return text.split(". ")[0].rstrip(".")


def role(obj) -> str:
    if inspect.isclass(obj):
        return "exc" if issubclass(obj, BaseException) else "class"
    return "func"


def write(path: Path) -> None:
    named = {n for names in GROUPS.values() for n in names}
    missing = sorted(set(ci.__all__) - named - {"LAWS", "physics", "__version__"})
    if missing:  # a name added to the package and not to this page
        raise RuntimeError(f"docs/_ext/package_names.py: place {missing} in a group")
    out = [
        "# The package: `crater_infer`",
        "",
        "The names `import crater_infer as ci` gives, each imported on first use (so `import",
        "crater_infer` stays quick), with where each is documented; `ci.LAWS` is every crater",
        "law by name ({py:data}`crater_infer.physics.laws.LAWS`) and `ci.physics` the physics.",
        "",
    ]
    for group, names in GROUPS.items():
        out += [f"## {group}", "", "| name | what | documented as |", "|---|---|---|"]
        for name in names:
            obj = getattr(ci, name)
            target = f"{obj.__module__}.{obj.__qualname__}"
            out.append(f"| `ci.{name}` | {first_sentence(obj)} | {{py:{role(obj)}}}`{target}` |")
        out.append("")
    path.write_text("\n".join(out))
