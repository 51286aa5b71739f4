"""The PRNG keys computed in NumPy are JAX's, bit for bit."""

import jax
import numpy as np
import pytest

from crater_infer.inference.keys import prng_key, split


@pytest.mark.parametrize("seed", [0, 1, 12345, 2**32 - 1, 2**40 + 7])
def test_numpy_keys_are_jaxs(seed):
    key = jax.random.PRNGKey(seed)
    assert (np.asarray(key) == prng_key(seed)).all()
    for n in (1, 2, 4, 7, 1000):
        assert (np.asarray(jax.random.split(key, n)) == split(prng_key(seed), n)).all()
    sub = split(prng_key(seed), 3)[2]  # a split of a split, as the fit's keys are used
    assert (np.asarray(jax.random.split(jax.random.split(key, 3)[2], 4)) == split(sub, 4)).all()
