"""The observables' records: each measured quantity's facts in one place, read by the
schema, the model and the forward model."""

import jax.numpy as jnp
import numpy as np

from crater_infer import physics as ph
from crater_infer.campaign import schema
from crater_infer.campaign.units import DIMENSIONS, unit_factor


def test_every_observable_is_one_complete_record():
    assert (
        ph.observables.SHIPPED == tuple(ph.OBSERVABLES) == ("Dc", "dc", "Dg", "morphology", "Estar")
    )
    assert ph.SIZES == ("Dc", "dc", "Dg")
    for name, o in ph.OBSERVABLES.items():
        assert o.name == name and o.meaning.startswith("the ") and o.reference
        assert o.family in (ph.observables.POSITIVE, ph.observables.LABELS)
        assert (o.log_value is not None) == o.size
        if o.quantity is None:  # labels: no unit, no range, a Bernoulli block
            assert o.family == ph.observables.LABELS and o.unit is None and o.plausible is None
            continue
        assert o.quantity in DIMENSIONS and o.scatter in o.params
        assert unit_factor(o.unit, o.quantity, name) > 0  # pint reads its unit
        lo, hi = o.plausible
        assert 0 < lo < hi


def test_the_schema_reads_the_records():
    for name, o in ph.OBSERVABLES.items():
        columns = schema.IMPACT_COLUMNS if o.table == "impacts" else schema.TRANSITION_COLUMNS
        assert name in columns and columns[name] == o.quantity
        if o.plausible is not None:
            assert schema.PLAUSIBLE[name] == (*o.plausible, o.unit)
            assert schema.MEANINGS[name] == o.meaning
        if o.err_plausible is not None:
            assert schema.PLAUSIBLE[f"{name}_err"] == (*o.err_plausible, o.unit)
            assert f"{name}_err" in columns and f"{name}_err" in schema.ZERO_ALLOWED
        for spelling in o.synonyms:
            assert schema.SYNONYMS[spelling] == name


def test_the_forward_model_evaluates_each_record_at_its_impacts():
    law = ph.get_law("sh")
    p = {"C": 1.74, "beta": 0.17, "alpha": 0.2, "C1": 1.1, "C2": 0.3}
    n = 7
    x = ph.Impact(
        jnp.geomspace(1e-6, 1e-3, n),
        jnp.full(n, 3e-3),
        jnp.full(n, 1000.0),
        jnp.full(n, 0.072),
        jnp.full(n, 1e-3),
        jnp.full(n, 90e-6),
        jnp.full(n, 2520.0),
        jnp.full(n, 0.6),
    )
    every = ph.log_observables(law, p, x)
    log_Dc = law.log_diameter(p, x)
    assert np.allclose(every["Dc"], log_Dc, rtol=0, atol=0)
    assert np.allclose(every["dc"], np.log(0.2) + log_Dc, rtol=0, atol=1e-15)
    expected = ph.log_residue_diameter_from_log(
        x.D, log_Dc, x.d_grain, x.rho, x.rho_grain, x.sigma, 1.1, 0.3
    )
    assert np.array_equal(every["Dg"], expected)
    # at some impacts only, as the model asks: the same values at those rows
    rows = jnp.array([1, 4, 6])
    some = ph.log_observables(law, p, x, need=("dc", "Dg"), index={"dc": rows, "Dg": rows})
    assert set(some) == {"dc", "Dg"}
    for name in some:
        assert np.allclose(some[name], every[name][rows], rtol=1e-15, atol=0)
