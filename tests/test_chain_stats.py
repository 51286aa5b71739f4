"""The fit's chain statistics (crater_infer.inference.chain_stats) against ArviZ's own."""

import warnings

import numpy as np
import pytest
import xarray as xr
from arviz_stats import psense
from arviz_stats.base import array_stats

from crater_infer.inference import chain_stats

TOL = 1e-10


def _ar1(rng, shape, phi):
    """Autocorrelated chains (..., chain, draw)."""
    noise = rng.normal(size=shape)
    out = np.empty(shape)
    out[..., 0] = noise[..., 0]
    for t in range(1, shape[-1]):
        out[..., t] = phi * out[..., t - 1] + noise[..., t]
    return out


def _cases():
    rng = np.random.default_rng(7)
    yield "mixing", rng.normal(size=(3, 4, 500))
    yield "sticky", _ar1(rng, (3, 4, 400), 0.95)
    yield "anticorrelated", _ar1(rng, (2, 4, 300), -0.6)
    yield "odd draws", _ar1(rng, (2, 3, 101), 0.5)
    yield "few draws", rng.normal(size=(2, 2, 5))
    yield "ties", np.round(_ar1(rng, (2, 4, 200), 0.7))
    yield "stuck chain", np.concatenate([rng.normal(size=(1, 3, 200)), np.ones((1, 1, 200))], 1)
    yield "constant", np.full((1, 4, 100), 2.5)
    yield "skewed", np.exp(3 * rng.normal(size=(2, 4, 250)))
    yield "one chain", rng.normal(size=(2, 1, 300))
    nan = rng.normal(size=(1, 4, 100))
    nan[0, 2, 10] = np.nan
    yield "nan", nan


CASES = dict(_cases())


def _close(ours, theirs):
    np.testing.assert_allclose(ours, theirs, rtol=TOL, atol=TOL, equal_nan=True)


@pytest.mark.parametrize("case", CASES)
def test_rhat_ess_mcse_equal_arviz(case):
    ary = CASES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _close(chain_stats.rhat(ary), array_stats.rhat(ary))
        _close(chain_stats.ess(ary, "bulk"), array_stats.ess(ary, method="bulk"))
        for prob in (0.94, 0.05):
            _close(
                chain_stats.ess(ary, "tail", prob), array_stats.ess(ary, method="tail", prob=prob)
            )
        _close(chain_stats.ess(ary, "mean"), array_stats.ess(ary, method="mean"))
        _close(chain_stats.mcse_mean(ary), array_stats.mcse(ary, method="mean"))
    if not np.isnan(ary).any():
        _close(chain_stats.hdi(ary, 0.94), array_stats.hdi(ary, 0.94, axis=(-2, -1)))


def test_bfmi_equals_arviz():
    energy = _ar1(np.random.default_rng(3), (4, 500), 0.8)
    _close(chain_stats.bfmi(energy), array_stats.bfmi(energy))


def test_ess_needs_a_known_method():
    with pytest.raises(ValueError, match="one of bulk, tail, mean"):
        chain_stats.ess(np.zeros((1, 4, 10)), "median")
    with pytest.raises(TypeError, match="prob"):
        chain_stats.ess(np.zeros((1, 4, 10)), "tail")


def _tree(rng, prior_scale, n_obs=30):
    """A posterior of two constants with a log prior and a pointwise log likelihood."""
    coords = {"chain": np.arange(4), "draw": np.arange(500)}
    a = _ar1(rng, (4, 500), 0.3)
    b = rng.normal(size=(4, 500)) * 0.2 + 1
    y = rng.normal(size=n_obs)
    loglik = -0.5 * (y[None, None, :] - a[..., None]) ** 2 - 0.5 * np.log(2 * np.pi)
    prior = {"a": -0.5 * (a / prior_scale) ** 2, "b": -b}
    dims = ("chain", "draw")
    return xr.DataTree.from_dict(
        {
            "posterior": xr.Dataset({"a": (dims, a), "b": (dims, b)}, coords=coords),
            "log_prior": xr.Dataset({k: (dims, v) for k, v in prior.items()}, coords=coords),
            "log_likelihood": xr.Dataset(
                {"y": ((*dims, "obs"), loglik), "z": (dims, 0.1 * b)}, coords=coords
            ),
        }
    )


@pytest.mark.parametrize("prior_scale", [0.05, 1.0, 100.0])
def test_power_scaling_equals_arviz_psense(prior_scale):
    dt = _tree(np.random.default_rng(11), prior_scale)
    draws = np.stack([dt.posterior[n].values for n in ("a", "b")])
    for group, name in (("prior", "log_prior"), ("likelihood", "log_likelihood")):
        ds = dt[name].dataset
        component = sum(ds[v].values.reshape(4, 500, -1).sum(-1) for v in ds.data_vars)
        ours = chain_stats.power_scale_sensitivity(draws, component)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            theirs = psense(dt, var_names=["a", "b"], group=group)
        _close(ours, [float(theirs[n]) for n in ("a", "b")])


def test_a_fits_sensitivity_equals_arviz_psense(dc_fit):
    from crater_infer.inference.diagnostics import sensitivity

    _, result, _ = dc_fit
    dt = result.datatree
    found = sensitivity(dt)
    assert found
    names = list(found)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prior = psense(dt, var_names=names, group="prior")
        like = psense(dt, var_names=names, group="likelihood")
    for n in names:
        _close(found[n]["prior"], float(prior[n]))
        _close(found[n]["likelihood"], float(like[n]))


def test_scipys_three_functions_equal_scipys():
    """The normal quantile, log-sum-exp and FFT lengths the statistics use without SciPy."""
    from scipy.fftpack import next_fast_len
    from scipy.special import logsumexp, ndtri

    p = np.concatenate([np.linspace(0, 1, 200_001), np.logspace(-300, -1, 3000), [-0.1, 1.1]])
    p = np.concatenate([p, 1 - p])
    ours, theirs = chain_stats.ndtri(p), ndtri(p)
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(theirs))
    np.testing.assert_allclose(ours, theirs, rtol=4e-15, atol=0)  # AS 241: about 1e-16
    x = np.random.default_rng(3).normal(size=(300, 7)) * 40
    x[:, 1], x[:, 2], x[0, 3] = -np.inf, np.nan, np.inf
    np.testing.assert_allclose(chain_stats.logsumexp(x, axis=0), logsumexp(x, axis=0), rtol=1e-14)
    assert chain_stats.logsumexp(x[:, 0]) == pytest.approx(logsumexp(x[:, 0]), rel=1e-14)
    assert [chain_stats.next_fast_len(n) for n in range(1, 5001)] == [
        next_fast_len(n) for n in range(1, 5001)
    ]


def test_a_fit_imports_no_scipy_stats(tmp_path):
    """The fit's path leaves scipy.stats (and arviz_stats with it) unimported, and SciPy's
    special functions and FFT unloaded."""
    import subprocess
    import sys

    from .helpers import campaign

    campaign(tmp_path, keep=("Dc",), seed=5)
    code = (
        "import sys; import crater_infer as ci;"
        f"ci.fit({str(tmp_path / 'c')!r}, 'sh', chains=2, draws=200, warmup=200);"
        "print(sorted(m for m in ('scipy.stats', 'arviz_stats', 'scipy.special') "
        "if m in sys.modules), type(sys.modules['scipy.fft']).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[] _LazyModule"


def _psis_cases():
    rng = np.random.default_rng(5)
    yield "normal", rng.normal(size=(4000, 40)), 1.0
    yield "heavy", -np.exp(2.5 * rng.normal(size=(4000, 20))), 1.0
    yield "r_eff below 1", rng.normal(size=(2000, 10)) * 3, 0.4
    yield "r_eff above 1", rng.normal(size=(2000, 10)), 1.7
    yield "few draws", rng.normal(size=(100, 8)), 1.0  # a fifth of the draws in the tail
    ties = np.round(rng.normal(size=(1000, 6)), 1)  # many equal weights in each tail
    yield "ties", ties, 1.0


PSIS = {name: (ll, r_eff) for name, ll, r_eff in _psis_cases()}


@pytest.mark.parametrize("case", PSIS)
def test_psis_equals_arviz_psislw(case):
    ll, r_eff = PSIS[case]
    log_w, k = chain_stats.psis(ll, r_eff)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        their_w, their_k = array_stats.psislw(ll.T, r_eff=r_eff)
    np.testing.assert_allclose(k, their_k, rtol=0, atol=1e-12, equal_nan=True)
    _close(log_w, their_w.T)


def test_psis_equals_arviz_on_a_fit(dc_fit):
    _, result, _ = dc_fit
    ll = result.datatree.log_likelihood["Dc"].values
    ll = ll.reshape(-1, ll.shape[-1])
    log_w, k = chain_stats.psis(ll)
    their_w, their_k = array_stats.psislw(ll.T)
    np.testing.assert_allclose(k, their_k, rtol=0, atol=1e-12)
    _close(log_w, their_w.T)


def test_psis_refuses_a_constant_tail():
    ll = np.random.default_rng(0).normal(size=(500, 3))
    ll[:, 1] = 0.25
    with pytest.raises(ValueError, match="tail values are the same"):
        chain_stats.psis(ll)
