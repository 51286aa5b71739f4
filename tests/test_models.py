"""Models assembled from what a campaign measured; priors; stiff log densities."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro import handlers

from crater_infer import InputError, load_campaign
from crater_infer import physics as ph
from crater_infer.inference import build_problem, model_transforms
from crater_infer.models import DEFAULT_PRIORS, check_law, check_prior

from .helpers import DATA, SHIPPED_LAWS, campaign


def sites(problem):
    tr = handlers.trace(handlers.seed(problem.model, 0)).get_trace(problem.data, obs=problem.obs)
    return {k for k, v in tr.items() if v["type"] == "sample"}


def test_dc_only_campaign_fits_only_the_diameter_law(tmp_path, monkeypatch):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    problem = build_problem(ds, "sh")
    assert problem.spec.observables == ("Dc",)
    assert problem.spec.parameter_names() == ["C", "beta", "sigma_Dc"]
    assert sites(problem) == {"C", "beta", "sigma_Dc", "Dc"}
    assert problem.data.configs is None

    # and it never solves for E* (nor computes V_imb or the residue)
    def boom(*a, **k):
        raise AssertionError("E* solved for a Dc-only campaign")

    monkeypatch.setattr(ph, "log_transition_energy", boom)
    monkeypatch.setattr(ph.observables, "log_residue_diameter_from_log", boom)
    compiled_model = model_transforms(problem)
    assert np.isfinite(
        float(compiled_model.potential_fn(compiled_model.z, problem.data, problem.obs))
    )


def test_full_campaign_has_every_block_and_contract_names():
    problem = build_problem(DATA / "zhao2015-design", "sh")
    assert problem.spec.observables == ("Dc", "dc", "Dg", "morphology", "Estar")
    assert problem.spec.parameter_names() == [
        "C",
        "beta",
        "sigma_Dc",
        "alpha",
        "sigma_dc",
        "C1",
        "C2",
        "sigma_Dg",
        "A",
        "phi_c",
        "sigma_Estar",
    ]


@pytest.mark.parametrize(
    "law, names",
    [
        ("sh-free", ["C", "beta", "gamma"]),
        ("sh-derived", ["alpha"]),
        ("quarter", ["K"]),
        ("spreading", ["k"]),
        ("spreading-clanet", ["k"]),
        ("power-e", ["K", "b"]),
    ],
)
def test_every_law_by_its_name(tmp_path, law, names):
    ds, _ = campaign(tmp_path, keep=("Dc", "dc"))
    problem = build_problem(ds, law)
    assert problem.spec.parameter_names()[: len(names)] == names
    assert "alpha" in problem.spec.parameter_names()  # depths bring alpha (once)
    assert problem.spec.parameter_names().count("alpha") == 1


def test_priors_have_reasons_and_physical_bounds():
    beta = ph.get_law("sh").params["beta"].prior
    assert beta["low"] == pytest.approx(1 / 7) and beta["high"] == pytest.approx(1 / 4)
    assert DEFAULT_PRIORS["alpha"]["high"] == pytest.approx(np.tan(np.radians(26)) / 2, abs=1e-3)
    assert DEFAULT_PRIORS["phi_c"]["high"] == pytest.approx(0.64)
    assert all(p.get("reason") for p in DEFAULT_PRIORS.values())


@pytest.mark.parametrize("name", SHIPPED_LAWS)
def test_every_shipped_law_record_is_valid(name):
    law = ph.get_law(name)
    for pname, p in law.params.items():
        assert check_prior(pname, p.prior) == dict(p.prior)  # a valid prior, with its reason
        assert p.prior["reason"] and math.isfinite(p.default)
    assert law.prefactor is None or law.prefactor in law.params
    check_law(law)  # finite, one value per impact, a gradient in every parameter


def test_prior_overrides_from_python_and_campaign_toml(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    ds.attrs["priors"] = json.dumps({"beta": {"dist": "normal", "loc": 0.2, "scale": 0.01}})
    problem = build_problem(ds, "sh")
    assert problem.priors["beta"]["dist"] == "normal" and problem.priors["beta"]["loc"] == 0.2
    problem = build_problem(ds, "sh", priors={"beta": {"dist": "fixed", "value": 0.17}})
    assert problem.priors["beta"] == {"dist": "fixed", "value": 0.17, "reason": "set by the user"}
    assert "beta" not in sites(problem)


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"beta": {"dist": "gamma"}}, "unknown dist 'gamma'"),
        ({"beta": {"dist": "normal", "loc": 0.2}}, "normal needs scale"),
        ({"beta": {"dist": "uniform", "low": 0.3, "high": 0.2}}, "low must be below high"),
        ({"A": {"dist": "normal", "loc": 1, "scale": 1}}, "no such parameter"),
    ],
)
def test_bad_priors_are_refused(tmp_path, spec, message):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    with pytest.raises(InputError, match=message):
        build_problem(ds, "sh", priors=spec)


def test_options_are_checked(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    with pytest.raises(InputError, match="unknown likelihood"):
        build_problem(ds, "sh", likelihood="cauchy")
    with pytest.raises(InputError, match="no free prefactor"):
        build_problem(ds, "sh-derived", pool=("liquid",))
    with pytest.raises(InputError, match="h_err"):
        build_problem(ds, "sh", eiv=True)
    with pytest.raises(InputError, match="'Dx' is not an observable; the observables are Dc, "):
        build_problem(ds, "sh", observables=("Dc", "Dx"))
    with pytest.raises(InputError, match="does not measure Estar; it measures Dc$"):
        build_problem(ds, "sh", observables=("Estar",))


def stiff_campaign(tmp_path):
    """E from 1e-8 to 1e-2 J, viscosities from water (1 mPa s) to glycerol (1.4 Pa s)."""
    rng = np.random.default_rng(0)
    rows = ["liquid,grain,D [mm],E [J],Dc [mm],morphology"]
    for liquid, rho in (("water", 998.2), ("glycerol-80wt", 1207.9), ("glycerol", 1261.3)):
        for D in (1.4e-3, 4.6e-3):
            for E in np.geomspace(1e-8, 1e-2, 15):
                Dc = float(np.exp(ph.log_crater_diameter_sh(E, D, rho, 1.74, 0.17)))
                Dc *= np.exp(rng.normal(0, 0.05))
                label = "ring" if E < 1e-5 else "splash"
                rows.append(f"{liquid},glass-90um,{D * 1e3},{E},{Dc * 1e3},{label}")
    (tmp_path / "stiff.csv").write_text("\n".join(rows) + "\n")
    return load_campaign(tmp_path / "stiff.csv")


@pytest.mark.parametrize("law", ["sh", "spreading", "quarter", "sh-free"])
def test_stiff_campaign_log_density_and_gradient_finite(tmp_path, law):
    ds = stiff_campaign(tmp_path)
    problem = build_problem(ds, law)
    assert problem.spec.observables == ("Dc", "morphology")
    compiled_model = model_transforms(problem)
    flat0, unravel = jax.flatten_util.ravel_pytree(compiled_model.z)
    f = jax.jit(
        jax.value_and_grad(
            lambda v: compiled_model.potential_fn(unravel(v), problem.data, problem.obs)
        )
    )
    value, grad = f(flat0)  # at the prior median
    assert np.isfinite(float(value)) and bool(jnp.all(jnp.isfinite(grad)))
    # 200 points spread over the unconstrained space: never NaN; where a parameter set has
    # no physical jamming root the potential is +inf (the sampler rejects it), never NaN
    points = flat0 + 2.0 * jax.random.normal(jax.random.PRNGKey(1), (200, flat0.size))
    finite = 0
    for v in points:
        value, grad = f(v)
        assert not np.isnan(float(value)), v
        if np.isfinite(float(value)):
            finite += 1
            assert bool(jnp.all(jnp.isfinite(grad))), v
        else:
            assert float(value) == np.inf
    assert finite >= 100


def test_padding_to_buckets_is_masked_and_stripped(tmp_path):
    from crater_infer.models.data import bucket, build_data

    assert [bucket(n) for n in (1, 16, 17, 100, 498, 512, 513)] == [16, 16, 20, 112, 512, 512, 640]
    assert all(n <= bucket(n) <= max(16, 1.25 * n) for n in range(1, 5000))
    ds, _ = campaign(tmp_path, seed=9)
    problem = build_problem(ds, "sh")
    n = problem.counts
    assert n["impact"] == ds.sizes["impact"] and problem.data.impacts.D.shape[0] == bucket(
        n["impact"]
    )
    for b in problem.spec.observables:
        mask = np.asarray(getattr(problem.data, b).mask)
        assert mask.shape[0] == bucket(n[b]) and mask[: n[b]].all() and not mask[n[b] :].any()
        assert problem.real_obs[b].shape == (n[b],)
    # the padded model's log density is the unpadded one's
    unpadded = build_problem(ds, "sh")
    unpadded.data, unpadded.obs, _, _ = build_data(ds, problem.spec.observables, pad=False)
    info_pad, info_raw = model_transforms(problem), model_transforms(unpadded)
    u_pad = info_pad.potential_fn(info_pad.z, problem.data, problem.obs)
    u_raw = info_raw.potential_fn(info_raw.z, unpadded.data, unpadded.obs)
    assert float(u_pad) == pytest.approx(float(u_raw), rel=1e-12)
