"""The private parts of JAX and NumPyro in crater_infer.base.jax_internals, checked on the
installed versions: a failure here names the part an upgrade moved."""

from importlib.metadata import version

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from numpyro.infer import SVI, Trace_ELBO
from numpyro.infer.autoguide import AutoMultivariateNormal

from crater_infer.base import jax_internals


def _minor(text: str) -> tuple[int, int]:
    major, minor = text.split(".")[:2]
    return int(major), int(minor)


@pytest.mark.parametrize("package", sorted(jax_internals.KNOWN))
def test_the_installed_versions_are_known(package):
    low, high = (_minor(v) for v in jax_internals.KNOWN[package])
    installed = version(package)
    assert low <= _minor(installed) <= high, (
        f"{package} {installed} is outside the versions jax_internals is known to work on "
        f"({low[0]}.{low[1]} to {high[0]}.{high[1]}): check each part of "
        "crater_infer/base/jax_internals.py on it, then widen KNOWN"
    )


def test_the_cache_repair_is_in_place():
    """JAX's cache still has the layout the repair patches (LRUCache.get, the
    decompression of an entry): the repair installs itself, once."""
    from jax._src import lru_cache

    assert jax_internals.drop_damaged_cache_entries(), "JAX's cache moved: see the repair"
    assert lru_cache.LRUCache.get._crater_infer
    patched = lru_cache.LRUCache.get
    assert jax_internals.drop_damaged_cache_entries()
    assert lru_cache.LRUCache.get is patched  # not wrapped twice


def test_guide_sites_are_the_guides_packing_order():
    """The guide's latent vector packs its sites in the order guide_sites gives."""

    def model():
        numpyro.sample("b", dist.Normal(0, 1).expand([2]))
        numpyro.sample("a", dist.Normal(0, 1))
        numpyro.sample("c", dist.Normal(0, 1).expand([3]))

    guide = AutoMultivariateNormal(model)
    svi = SVI(model, guide, numpyro.optim.Adam(1e-3), Trace_ELBO())
    import jax

    svi.init(jax.random.PRNGKey(0))
    sites = jax_internals.guide_sites(guide)
    assert sorted(sites) == ["a", "b", "c"]
    unpacked = guide._unpack_latent(jnp.arange(6.0))
    packed = np.concatenate([np.ravel(unpacked[k]) for k in sites])
    assert (packed == np.arange(6.0)).all()
