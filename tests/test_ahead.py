"""Programs compiled ahead: a second process loads the traced programs instead of tracing."""

import json
import os
import subprocess
import sys

import jax.numpy as jnp
import numpy as np
import pytest

from crater_infer.inference import ahead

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
                  "ppc": r.datatree.posterior_predictive["Dc"].values[0, :3].tolist()}))
"""


def _run(folder, cache):
    env = {**os.environ, "CRATER_INFER_JAX_CACHE": "off"}
    out = subprocess.run(
        [sys.executable, "-c", FIT, str(folder), str(cache)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


MODEL_PROGRAMS = ("_newton", "steps", "init", "posterior_pass", "prior_pass", "flat")


@pytest.mark.slow
def test_a_second_process_traces_no_model_program_and_draws_the_same(tmp_path):
    campaign(tmp_path, keep=("Dc", "dc"), seed=2)
    cache = tmp_path / "cache"
    first = _run(tmp_path / "c", cache)
    assert any(name.startswith(MODEL_PROGRAMS) for name in first["traced"])
    assert len(list((cache / "crater_infer_exports").glob("*.bin"))) >= 5
    second = _run(tmp_path / "c", cache)
    again = [n for n in second["traced"] if n.startswith(MODEL_PROGRAMS)]
    assert not again, f"traced again in the second process: {again}"
    assert second["beta"] == first["beta"] and second["ppc"] == first["ppc"]


def test_a_damaged_store_file_is_exported_afresh(tmp_path, monkeypatch):
    monkeypatch.setattr(ahead, "store_folder", lambda: tmp_path)

    def fn(x, y):
        return {"s": jnp.sum(x * y), "x": 2 * x}

    example = (jnp.ones(3), jnp.ones(3))
    first = ahead.Program(fn, example, key="toy")
    files = list(tmp_path.glob("*.bin"))
    assert len(files) == 1
    files[0].write_bytes(b"not an export")
    again = ahead.Program(fn, example, key="toy")
    got = again(jnp.arange(3.0), jnp.full(3, 2.0))
    assert float(got["s"]) == 6.0 and np.array_equal(np.asarray(got["x"]), [0.0, 2.0, 4.0])
    assert first(jnp.arange(3.0), jnp.full(3, 2.0))["s"] == got["s"]
    with pytest.raises(TypeError):
        again((jnp.ones(3),), jnp.ones(3))  # another structure is refused, not misread


def test_a_changed_program_gets_another_file(tmp_path, monkeypatch):
    monkeypatch.setattr(ahead, "store_folder", lambda: tmp_path)
    ahead.Program(lambda x: x + 1, (jnp.ones(2),), key="a")
    ahead.Program(lambda x: x + 1, (jnp.ones(3),), key="a")  # other shapes
    ahead.Program(lambda x: x + 1, (jnp.ones(2),), key="b")  # another structure
    assert len(list(tmp_path.glob("*.bin"))) == 3
    monkeypatch.setattr(ahead, "source_hash", lambda: "edited")  # an edited package
    ahead.Program(lambda x: x + 2, (jnp.ones(2),), key="a")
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
