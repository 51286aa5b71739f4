"""The package's layout: layers import one way, and moving code changed no result."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crater_infer import fit
from crater_infer.base.options import COMPARED, REPORTED

from .helpers import DATA

PACKAGE = Path(__file__).resolve().parents[1] / "crater_infer"
# physics -> campaign -> models -> inference -> comparison -> plots -> workflows -> cli; the
# base modules (errors, io, configuration, paths, version, options) sit below them all
LAYERS = {
    "errors": 0,
    "_version": 0,
    "base": 0,
    "physics": 1,
    "campaign": 2,
    "models": 3,
    "inference": 4,
    "comparison": 5,
    "plots": 6,
    "workflows": 7,
    "cli": 8,
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, text: str | None = None):
    """(imported module, names) of every crater_infer import in a file, made absolute."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("crater_infer"):
                    yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("crater_infer"):
                yield target, tuple(a.name for a in node.names)


def _layer(module: str):
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


def test_every_module_has_a_layer():
    assert [p for p in _modules() if _layer(_module_name(p)) is None] == []


def test_no_module_imports_from_a_layer_above_it_nor_the_package_init():
    upward, from_init = [], []
    for path in _modules():
        here = _layer(_module_name(path))
        for target, names in _imports(path):
            if target == "crater_infer":
                # `from .. import physics` names a layer; `from .. import __version__` the init
                for n in names:
                    if _layer(f"crater_infer.{n}") is None:
                        from_init.append((_module_name(path), n))
                    elif _layer(f"crater_infer.{n}") > here:
                        upward.append((_module_name(path), f"crater_infer.{n}"))
            elif _layer(target) is not None and _layer(target) > here:
                upward.append((_module_name(path), target))
    assert upward == []
    assert from_init == []


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_uses(path: Path, text: str | None = None):
    """Another module's private names a file imports, or reaches through a module or name
    it imported (``rp._png``)."""
    text = path.read_text() if text is None else text
    found = [(t, n) for t, names in _imports(path, text) for n in names if _private(n)]
    tree = ast.parse(text)
    aliases = {
        a.asname or a.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        and (node.level or (node.module or "").startswith("crater_infer"))
        for a in node.names
    }
    found += [
        (node.value.id, node.attr)
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id in aliases
        and _private(node.attr)
        and node.attr not in ("_replace", "_asdict", "_fields", "_make")  # NamedTuple's API
    ]
    return found


def test_no_module_uses_another_modules_private_names():
    assert [(_module_name(p), u) for p in _modules() for u in _private_uses(p)] == []
    # the check sees both forms
    path = PACKAGE / "workflows" / "design.py"
    text = path.read_text() + "\nfrom ..campaign.load import _x\nfrom . import pages\npages._y\n"
    assert _private_uses(path, text) == [("crater_infer.campaign.load", "_x"), ("pages", "_y")]


def test_the_import_graph_test_catches_an_upward_import():
    path = PACKAGE / "physics" / "kinematics.py"
    text = path.read_text() + "\nfrom ..comparison import compare\nfrom .. import models\n"
    found = [(t, n) for t, n in _imports(path, text) if t.count(".") or n != ("physics",)]
    assert ("crater_infer.comparison", ("compare",)) in found
    assert ("crater_infer", ("models",)) in found


def test_physics_never_imports_numpyro():
    for path in (PACKAGE / "physics").rglob("*.py"):
        assert "numpyro" not in path.read_text(), path


REFERENCE = json.loads((Path(__file__).parent / "data" / "reference_fits.json").read_text())
CASES = [k for k in REFERENCE if not k.startswith("_")]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_shipped_campaign_fits_are_unchanged(case):
    ref = REFERENCE[case]
    kwargs = dict(ref["kwargs"])
    kwargs["campaign"] = DATA / Path(kwargs["campaign"]).name
    kwargs["pool"] = tuple(kwargs.get("pool", ()))
    result = fit(**kwargs)
    post = result.datatree.posterior
    # the same parameters (a pooled fit now also reports each group's constant)
    assert [n for n in result.parameters if "[" not in n] == list(ref["mean"])
    # the same seed gives the same draws: Laplace draws to 1e-4 of a posterior sd (on the
    # recording machine to 1e-6; on a CPU with other vector instructions XLA rounds
    # otherwise, and the mode moves by up to 2e-5 sd); NUTS trajectories amplify
    # rounding-level changes (a root solved to 2e-14 by another method) over hundreds of
    # iterations, so to a thousandth where the first draw is the recorded one; where it is
    # not (another CPU: the trajectories part within the warmup), the draws are another
    # Monte Carlo sample of the same posterior, held to its Monte Carlo error (2 x 200
    # draws: means within 0.15 sd, sds within 15%; measured 0.03 and 0.05)
    nuts = kwargs["method"] != "laplace"
    first = {n: float(post[n].values[0, 0]) for n in ref["mean"]}
    same = all(abs(first[n] - ref["first_draw"][n]) < 1e-3 * ref["sd"][n] for n in first)
    tol = 1e-4 if not nuts else 1e-3 if same else 0.15
    for name in ref["mean"]:
        sd = ref["sd"][name]
        assert abs(float(post[name].mean()) - ref["mean"][name]) < tol * sd, name
        assert abs(float(post[name].std()) - sd) < tol * sd, name
        if not nuts:
            assert abs(first[name] - ref["first_draw"][name]) < tol * sd, name
    ll = sum(float(result.datatree.log_likelihood[b].sum()) for b in result.spec.observables)
    assert np.isclose(ll, ref["ll_sum"], rtol=1e-4 if not nuts else 1e-6 if same else 1e-3)


def test_readme_law_table_is_the_registrys():
    from crater_infer import physics as ph

    readme = (PACKAGE.parent / "README.md").read_text()
    assert ph.law_table() in readme, "regenerate with crater_infer.physics.law_table()"


def test_one_word_for_the_observables_a_fit_uses(tmp_path):
    import inspect

    from crater_infer import cli
    from crater_infer.base.options import CALIBRATION
    from crater_infer.comparison import compare
    from crater_infer.inference import fit as fit_function
    from crater_infer.workflows.calibrate import calibrate

    for function in (fit_function, compare, calibrate):
        assert "observables" in inspect.signature(function).parameters, function
        assert "blocks" not in inspect.signature(function).parameters, function  # its old name
    parser = cli.build_parser()
    for command in (["compare", "c"], ["calibrate", "--out", "o"]):
        assert parser.parse_args([*command, "--observables", "Dc"]).observables == "Dc"
    # the laws each command weighs by default are the library's
    from crater_infer.workflows.report import write_report

    assert parser.parse_args(["compare", "c"]).models.split(",") == list(COMPARED)
    assert parser.parse_args(["report"]).models.split(",") == list(REPORTED)
    assert inspect.signature(compare).parameters["models"].default == COMPARED
    assert inspect.signature(write_report).parameters["models"].default == REPORTED
    args = parser.parse_args(["calibrate", "--out", "o"])
    assert (args.chains, args.draws) == (CALIBRATION.chains, CALIBRATION.draws)


HEAVY = ("jax", "numpyro", "arviz", "arviz_base", "arviz_stats", "xarray", "pandas", "pint")
_IMPORTED = f"""
import contextlib, io, sys
from crater_infer.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    main(sys.argv[1:])
print(" ".join(sorted({{m.split(".")[0] for m in sys.modules}} & {set(HEAVY)!r})))
"""


@pytest.mark.parametrize(
    "argv", [["--help"], ["validate", str(DATA / "examples" / "my-campaign.csv")]]
)
def test_help_and_validate_import_no_jax_xarray_pandas_arviz_or_pint(argv):
    run = subprocess.run(
        [sys.executable, "-c", _IMPORTED, *argv],
        capture_output=True,
        text=True,
        check=True,
    )
    assert run.stdout.split() == [], run.stdout


def test_the_import_check_sees_an_import():
    code = "import xarray\n" + _IMPORTED
    run = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True)
    assert run.stdout.split() == ["pandas", "xarray"], run.stdout


def test_the_samplers_are_those_the_command_line_names():
    # base/options.py names them without importing JAX (--help); METHODS takes its names
    # from there, each method's record by its own name
    from crater_infer.base.options import METHOD, METHOD_NAMES
    from crater_infer.inference.samplers import METHODS

    assert all(METHODS[name].name == name for name in METHOD_NAMES) and METHOD in METHODS
    assert [m.name for m in METHODS.values() if m.mcmc] == ["nuts"]
    assert all(m.bridge_evidence <= m.mcmc for m in METHODS.values())  # bridges need chains


def test_the_readmes_run_times_are_the_benchmarks_results():
    import json

    from benchmarks.first_contact import readme_section

    results = json.loads((PACKAGE.parent / "benchmarks/results/first_contact.json").read_text())
    readme = (PACKAGE.parent / "README.md").read_text()
    assert readme_section(results) in readme, "regenerate with python -m benchmarks.first_contact"


def _module_graph() -> dict:
    """Each module's crater_infer imports (inside functions too), as modules: ``from . import
    x`` names the submodule x where there is one, else the package's ``__init__``."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        edges = set()
        for target, names in _imports(path):
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            edges.update(subs)
            if len(subs) < len(names) or not names:
                edges.add(target)
        edges.discard(name)
        graph[name] = edges & set(modules)
    return graph


def test_no_import_circle():
    """No two modules import each other, directly or around a circle, counting the imports
    made inside functions (a package's ``__init__`` re-exporting its modules aside)."""
    graph = _module_graph()
    inits = {m for m in graph if (PACKAGE.parent / m.replace(".", "/") / "__init__.py").exists()}
    circles, state = [], {}

    def visit(m, path):
        state[m] = "open"
        for n in sorted(graph[m]):
            if n in inits and m.startswith(n + "."):
                continue  # a module reading its own package's re-exports
            if state.get(n) == "open":
                circles.append(path[path.index(n) :] + [n])
            elif n not in state:
                visit(n, [*path, n])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert circles == []
