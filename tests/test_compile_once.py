"""Compile once per model structure: a second campaign of the same shapes compiles nothing."""

import json
import subprocess
import sys

import numpy as np
import pytest

from crater_infer import fit
from crater_infer.base.options import Sampling
from crater_infer.inference.compiles import compiles

from .helpers import campaign


@pytest.mark.slow
def test_a_second_same_shaped_campaign_compiles_nothing_and_matches_a_fresh_process(tmp_path):
    first, _ = campaign(tmp_path, keep=("Dc",), seed=1, name="first")
    second, _ = campaign(tmp_path, keep=("Dc",), seed=2, name="second")
    kwargs = dict(chains=2, draws=300, warmup=200, seed=7)
    fit(first, "sh", **kwargs)
    with compiles() as count:
        result = fit(second, "sh", **kwargs)
    assert count.count == 0, f"{count.count} compilations in the second fit"

    # the same seed in a fresh process gives the same draws
    script = (
        "import json, sys; import crater_infer as ci; "
        f"r = ci.fit(sys.argv[1], 'sh', **{kwargs!r}); "
        "print(json.dumps({k: r.datatree.posterior[k].values.tolist() for k in ('C', 'beta')}))"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "second")],
        capture_output=True,
        text=True,
        check=True,
        env={"CRATER_INFER_JAX_CACHE": "off", "PATH": "/usr/bin:/bin"},
    )
    fresh = json.loads(out.stdout.strip().splitlines()[-1])
    for k in ("C", "beta"):
        assert np.array_equal(np.asarray(fresh[k]), result.datatree.posterior[k].values), k


def test_campaigns_of_similar_sizes_share_the_compiled_model(tmp_path):
    # every observable: which impacts have depths, residues and labels differs by seed, so
    # the blocks' lengths differ; padded to the same buckets, they share one compilation
    first, _ = campaign(tmp_path, seed=3, name="a")
    second, _ = campaign(tmp_path, seed=4, name="b")
    assert int(np.isfinite(first.Dg).sum()) != int(np.isfinite(second.Dg).sum())
    fit(first, "quarter", method="laplace", draws=200)
    with compiles() as count:
        fit(second, "quarter", method="laplace", draws=200)
    assert count.count == 0


@pytest.mark.slow
def test_chains_run_as_two_halves_side_by_side_draw_what_one_call_draws(tmp_path, monkeypatch):
    from crater_infer.inference import samplers

    data, _ = campaign(tmp_path, keep=("Dc",), seed=5, name="halves")
    kwargs = dict(chains=4, draws=300, warmup=200, seed=3)
    fits = {}
    for n_cores in (2, 1):
        monkeypatch.setattr(samplers, "cores", lambda n=n_cores: n)
        fits[n_cores] = fit(data, "sh", **kwargs)
    assert (fits[2].sampler.parts, fits[1].sampler.parts) == (2, 1)
    for group in ("posterior", "sample_stats"):
        side_by_side, one_call = fits[2].datatree[group], fits[1].datatree[group]
        for k in one_call.data_vars:
            assert np.array_equal(side_by_side[k].values, one_call[k].values), (group, k)


def test_programs_compiled_ahead_are_the_ones_the_fit_runs(tmp_path, monkeypatch):
    """A comparison and a report start every law's programs compiling before the first fit
    (compile_ahead): the fit then makes none of its own."""
    from collections import OrderedDict

    from crater_infer.inference import transforms
    from crater_infer.inference.fit import compile_ahead

    monkeypatch.setattr(transforms, "_CACHE", OrderedDict())  # no compiled model at hand
    data, _ = campaign(tmp_path, keep=("Dc", "dc"), seed=9, name="ahead")
    fast = Sampling(method="laplace", draws=200)
    plain = fit(data, "quarter", sampling=fast)
    assert plain.runtime["programs"], "a fresh structure makes its programs"
    other, _ = campaign(tmp_path, keep=("Dc", "dc", "Dg"), seed=9, name="ahead-2")
    compile_ahead(other, "quarter", sampling=fast)
    ahead = fit(other, "quarter", sampling=fast)
    assert ahead.runtime["programs"] == {}  # all made ahead, none by the fit
    compile_ahead(other, "no-such-law", sampling=fast)  # left for the fit to refuse
