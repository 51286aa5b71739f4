"""Programs compiled ahead: a second process loads the traced programs instead of tracing."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from crater_infer.inference import program_store

from .helpers import campaign

FIT = """
import json, sys
import jax
traced = []
def listen(event, seconds, **kw):
    if event == "/jax/core/compile/jaxpr_trace_duration":
        traced.append(kw.get("fun_name", "?"))
jax.monitoring.register_event_duration_secs_listener(listen)
import crater_infer as ci
ci.enable_compilation_cache(sys.argv[2])
r = ci.fit(sys.argv[1], "sh", chains=2, draws=250, warmup=150, seed=5)
print(json.dumps({"traced": traced, "beta": r.datatree.posterior["beta"].values.tolist(),
                  "ppc": r.datatree.posterior_predictive["Dc"].values[0, :3].tolist(),
                  "files": {p.name: str(p.path) for p in r.transforms.programs()}}))
"""


def _run(folder, cache, wait=True):
    env = {**os.environ, "CRATER_INFER_JAX_CACHE": "off"}
    cmd = [sys.executable, "-c", FIT, str(folder), str(cache)]
    if not wait:
        return subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


MODEL_PROGRAMS = ("steps", "init", "forward", "flat")


@pytest.mark.slow
def test_a_second_process_traces_no_model_program_and_draws_the_same(tmp_path):
    campaign(tmp_path, keep=("Dc", "dc"), seed=2)
    cache = tmp_path / "cache"
    first = _run(tmp_path / "c", cache)
    assert any(name.startswith(MODEL_PROGRAMS) for name in first["traced"])
    # every program of the fit (NUTS's initialisation and steps, the forward program) stored
    stored = {p.name for p in (cache / "crater_infer_exports").glob("*.bin")}
    assert len(first["files"]) >= 3
    assert {Path(f).name for f in first["files"].values()} <= stored
    second = _run(tmp_path / "c", cache)
    again = [n for n in second["traced"] if n.startswith(MODEL_PROGRAMS)]
    assert not again, f"traced again in the second process: {again}"
    assert second["beta"] == first["beta"] and second["ppc"] == first["ppc"]


def test_a_damaged_store_file_is_exported_afresh(tmp_path, monkeypatch):
    monkeypatch.setattr(program_store, "store_folder", lambda: tmp_path)

    def fn(x, y):
        return {"s": jnp.sum(x * y), "x": 2 * x}

    example = (jnp.ones(3), jnp.ones(3))
    first = program_store.Program(fn, example, key="toy")
    files = list(tmp_path.glob("*.bin"))
    assert len(files) == 1
    files[0].write_bytes(b"not an export")
    again = program_store.Program(fn, example, key="toy")
    got = again(jnp.arange(3.0), jnp.full(3, 2.0))
    assert float(got["s"]) == 6.0 and np.array_equal(np.asarray(got["x"]), [0.0, 2.0, 4.0])
    assert first(jnp.arange(3.0), jnp.full(3, 2.0))["s"] == got["s"]
    with pytest.raises(TypeError):
        again((jnp.ones(3),), jnp.ones(3))  # another structure is refused, not misread


def test_a_changed_program_gets_another_file(tmp_path, monkeypatch):
    monkeypatch.setattr(program_store, "store_folder", lambda: tmp_path)
    program_store.Program(lambda x: x + 1, (jnp.ones(2),), key="a")
    program_store.Program(lambda x: x + 1, (jnp.ones(3),), key="a")  # other shapes
    program_store.Program(lambda x: x + 1, (jnp.ones(2),), key="b")  # another structure
    assert len(list(tmp_path.glob("*.bin"))) == 3
    monkeypatch.setattr(program_store, "source_hash", lambda: "edited")  # an edited package
    program_store.Program(lambda x: x + 2, (jnp.ones(2),), key="a")
    assert len(list(tmp_path.glob("*.bin"))) == 4


def test_user_laws_are_not_kept_across_processes(tmp_path):
    import crater_infer as ci
    from crater_infer.inference import build_problem, model_transforms

    ci.register_law(
        "toy-e",
        lambda p, x: jnp.log(p["K"]) + 0.2 * jnp.log(x.E),
        {"K": {"prior": {"dist": "lognormal", "loc": -3.0, "scale": 1.0}, "default": 0.05}},
    )
    try:
        ds, _ = campaign(tmp_path, keep=("Dc",), seed=3)
        assert model_transforms(build_problem(ds, "toy-e")).store_key is None
        assert model_transforms(build_problem(ds, "sh")).store_key is not None
    finally:
        ci.unregister_law("toy-e")


@pytest.mark.slow
def test_any_state_of_the_store_gives_the_draws_of_an_empty_one(tmp_path):
    campaign(tmp_path, keep=("Dc", "dc"), seed=2)
    folder = tmp_path / "c"
    draws = lambda r: (r["beta"], r["ppc"])
    cache = tmp_path / "cache"
    # two processes on an empty store at once: both succeed, with the same draws
    both = []
    for p in [_run(folder, cache, wait=False) for _ in range(2)]:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        both.append(json.loads(out.strip().splitlines()[-1]))
    empty = both[0]
    assert draws(both[1]) == draws(empty)
    # the steps program's export gone, the initialisation's kept (a kernel whose steps
    # needed its initialisation to have run in the same process crashed here)
    steps = [Path(f) for n, f in empty["files"].items() if n.endswith("-steps")]
    assert steps and all(p.exists() for p in steps)
    for p in steps:
        p.unlink()
    assert draws(_run(folder, cache)) == draws(empty)
    # a foreign file: the right header and checksum over another program's bytes
    for p in steps:
        body = b"\x00" * 8 + b"{}"
        p.write_bytes(program_store.MAGIC + hashlib.sha256(body).digest() + body)
    assert draws(_run(folder, cache)) == draws(empty)
    # every file under the cache folder, exports and JAX's entries, truncated to half
    for p in cache.rglob("*"):
        if p.is_file():
            p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    assert draws(_run(folder, cache)) == draws(empty)


def test_the_package_never_unpickles():
    import ast

    root = Path(program_store.__file__).resolve().parents[1]
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            names = [a.name for a in node.names]
            module = getattr(node, "module", None) or ""
            assert "pickle" not in names and not module.startswith("pickle"), path


def test_the_python_api_keeps_compiled_programs_by_default(tmp_path):
    ds_path = tmp_path / "c"
    campaign(tmp_path, keep=("Dc",), seed=4)
    code = "import crater_infer as ci, sys; ci.fit(sys.argv[1], 'sh', method='laplace', draws=100)"
    env = {k: v for k, v in os.environ.items() if k != "CRATER_INFER_JAX_CACHE"}
    env["HOME"] = str(tmp_path / "home")
    subprocess.run(
        [sys.executable, "-c", code, str(ds_path)], env=env, check=True, capture_output=True
    )
    exports = list((tmp_path / "home" / ".cache" / "crater_infer" / "jax").rglob("*.bin"))
    assert exports, "the Python API wrote no compiled program"
    off = code.replace(
        "import crater_infer as ci, sys;",
        "import crater_infer as ci, sys; ci.disable_compilation_cache();",
    )
    env["HOME"] = str(tmp_path / "home2")
    subprocess.run(
        [sys.executable, "-c", off, str(ds_path)], env=env, check=True, capture_output=True
    )
    assert not (tmp_path / "home2" / ".cache" / "crater_infer").exists()


def test_stored_output_trees_come_back_as_they_were(tmp_path, monkeypatch):
    monkeypatch.setattr(program_store, "store_folder", lambda: tmp_path)

    def fn(x):  # a dict with tuple keys, a NamedTuple, None, lists: what the programs return
        from crater_infer.physics import Impact

        return {("ll", "Dc"): x, ("ppc", "Dc"): [x, None]}, {"impact": Impact(*([x] * 8))}

    first = program_store.Program(fn, (jnp.ones(2),), key="trees")
    again = program_store.Program(fn, (jnp.ones(2),), key="trees")
    assert again.loaded and again.out_tree == first.out_tree
    out = again(jnp.arange(2.0))
    assert np.array_equal(np.asarray(out[0][("ll", "Dc")]), [0.0, 1.0])
