"""The forward program and the NumPy likelihood equal the NumPyro model they serve: the
pointwise log likelihood to rounding, new observations in distribution, prior draws
inside their priors."""

import numpy as np
import pytest
from numpyro.infer.util import log_likelihood

from crater_infer.inference import build_problem
from crater_infer.inference.datatree import predictive
from crater_infer.inference.keys import generator
from crater_infer.inference.pointwise import prior_samples
from crater_infer.inference.transforms import model_transforms

from .helpers import campaign

CASES = {
    "every block": dict(),
    "student": dict(likelihood="student"),
    "pooled": dict(pool=("grain",)),
    "eiv": dict(eiv=True, noise={"h_rel": 0.1, "D_rel": 0.05}),
}


def _near_the_centre(tmp_path, case, n, seed):
    """A test case's problem and ``n`` flat draws near its priors' centre (each site
    jittered)."""
    options = dict(CASES[case])
    noise = options.pop("noise", None)
    ds, _ = campaign(tmp_path, noise=noise, seed=3)
    problem = build_problem(ds, "sh", **options)
    compiled_model = model_transforms(problem)
    rng = np.random.default_rng(seed)
    u = {
        k: np.asarray(v)[None] + 0.05 * rng.standard_normal((n, *np.shape(v)))
        for k, v in compiled_model.z.items()
    }
    flat = np.stack([np.concatenate([np.ravel(u[k][i]) for k in sorted(u)]) for i in range(n)])
    return problem, compiled_model, flat


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_the_numpy_likelihood_equals_numpyros(tmp_path, case):
    n = 7
    problem, compiled_model, flat = _near_the_centre(tmp_path, case, n, seed=0)
    samples = compiled_model.constrain(flat, problem.data, problem.obs)
    sampled = {k: samples[k] for k in compiled_model.z}
    ours, new, det = predictive(
        compiled_model, problem, sampled, generator(np.array([0, 1])), rows=4
    )
    theirs = log_likelihood(problem.model, sampled, problem.data, obs=problem.obs)
    for b in problem.spec.observables:
        m = problem.counts[b]
        np.testing.assert_allclose(ours[b], np.asarray(theirs[b])[:, :m], rtol=1e-12, atol=1e-12)
        assert new[b].shape == (n, m) and np.all(np.isfinite(new[b]))
    for k, v in det.items():  # the deterministic sites, as the model's constraining gives them
        np.testing.assert_allclose(v, samples[k], rtol=1e-12)


def test_new_observations_follow_the_forecast(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=4)
    problem = build_problem(ds, "sh")
    compiled_model = model_transforms(problem)
    one = {k: np.repeat(np.asarray(v)[None], 4000, axis=0) for k, v in compiled_model.z.items()}
    flat = np.stack(
        [np.concatenate([np.ravel(one[k][i]) for k in sorted(one)]) for i in range(4000)]
    )
    samples = compiled_model.constrain(flat, problem.data, problem.obs)
    f = compiled_model.forecast({k: samples[k] for k in compiled_model.z}, problem.data)
    _, new, _ = predictive(
        compiled_model, problem, {k: samples[k] for k in compiled_model.z}, generator([5, 6]), 1000
    )
    m = problem.counts["Dc"]
    loc, scale = f["loc", "Dc"][0, :m], f["scale", "Dc"][0, :m]
    z = (np.log(new["Dc"]) - loc) / scale
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01


def test_prior_draws_follow_their_priors():
    priors = {
        "a": {"dist": "lognormal", "loc": 0.5, "scale": 0.2},
        "b": {"dist": "truncnormal", "loc": 0.6, "scale": 0.1, "low": 0.5, "high": 0.64},
        "c": {"dist": "uniform", "low": 1.0, "high": 2.0},
        "d": {"dist": "halfnormal", "scale": 0.3},
        "e": {"dist": "normal", "loc": -1.0, "scale": 2.0},
    }
    s = prior_samples(list(priors), priors, 20000, np.random.default_rng(1))
    assert abs(np.log(s["a"]).mean() - 0.5) < 0.01 and abs(np.log(s["a"]).std() - 0.2) < 0.01
    assert s["b"].min() >= 0.5 and s["b"].max() <= 0.64 and s["b"].size == 20000
    assert 1.0 <= s["c"].min() and s["c"].max() <= 2.0 and abs(s["c"].mean() - 1.5) < 0.01
    assert s["d"].min() >= 0 and abs(np.sqrt((s["d"] ** 2).mean()) - 0.3) < 0.01
    assert abs(s["e"].mean() + 1) < 0.05 and abs(s["e"].std() - 2) < 0.05


def test_the_numpy_prior_densities_equal_numpyros():
    from crater_infer.inference.pointwise import log_prior_density
    from crater_infer.models.priors import distribution

    priors = [
        {"dist": "lognormal", "loc": 0.5, "scale": 0.2},
        {"dist": "truncnormal", "loc": 0.6, "scale": 0.1, "low": 0.5, "high": 0.64},
        {"dist": "uniform", "low": 1.0, "high": 2.0},
        {"dist": "halfnormal", "scale": 0.3},
        {"dist": "normal", "loc": -1.0, "scale": 2.0},
    ]
    for spec in priors:
        d = distribution(spec)
        x = np.asarray(d.sample(__import__("jax").random.PRNGKey(0), (50,)))
        ours, theirs = log_prior_density(spec, x), np.asarray(d.log_prob(x))
        np.testing.assert_allclose(ours, theirs, rtol=1e-12)


@pytest.mark.parametrize("case", ["every block", "pooled", "eiv"])
def test_the_numpy_log_posterior_is_numpyros_potential(tmp_path, case):
    import jax

    from crater_infer.inference.pointwise import unconstrain

    problem, compiled_model, flat = _near_the_centre(tmp_path, case, 5, seed=2)
    ours = compiled_model.log_posterior(flat, problem.data, problem.obs)
    theirs = np.asarray(
        jax.vmap(lambda v: -compiled_model.flat_potential(v, problem.data, problem.obs))(flat)
    )
    np.testing.assert_allclose(ours, theirs, rtol=1e-10)
    # the inverse of the constraining, in NumPy
    values = compiled_model.constrain(flat, problem.data, problem.obs)
    back = unconstrain({k: values[k] for k in compiled_model.z}, problem.priors, compiled_model.z)
    np.testing.assert_allclose(back, flat, rtol=1e-9, atol=1e-9)
