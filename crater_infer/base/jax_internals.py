"""The private parts of JAX and NumPyro the package leans on, all of them, in one place.

Neither library offers these publicly. Each use names the versions it is known to work
on (:data:`KNOWN`). Where the private layout is missing, the package keeps the library's
own behaviour (it does not fail). ``tests/test_jax_internals.py`` checks each part on
the installed versions and fails loudly when an upgrade moves one:

- :func:`drop_damaged_cache_entries`: JAX's disk cache of compiled programs keeps an entry
  it cannot read and warns about it in every later run. Here such an entry is removed and
  the program compiled again (``jax._src.lru_cache.LRUCache.get``,
  ``jax._src.compilation_cache``).
- :func:`guide_sites`: the order in which NumPyro's ``AutoMultivariateNormal`` packs its
  latent vector (``AutoContinuous._init_locs``). SVI reads it to start the guide at the
  Laplace fit.
- ``inference/keys.py`` copies JAX's Threefry-2x32 key splitting into NumPy. It imports
  nothing private; ``tests/test_keys.py`` holds it to JAX's keys bit for bit.
"""

from pathlib import Path

KNOWN = {"jax": ("0.5", "0.12"), "numpyro": ("0.18", "0.22")}
"""The (oldest, newest) minor versions these parts are known to work on."""


def drop_damaged_cache_entries() -> bool:
    """Make JAX's disk cache drop an entry it cannot read (truncated, foreign), so the
    program is compiled and written again. The check is the same decompression that JAX
    does next anyway. Returns whether the repair is in place: False on a JAX whose cache
    is laid out otherwise, which keeps JAX's own behaviour."""
    try:
        from jax._src import compilation_cache as cc
        from jax._src import lru_cache
    except ImportError:
        return False
    cls = getattr(lru_cache, "LRUCache", None)
    if cls is None or not all(
        hasattr(cc, f) for f in ("decompress_executable", "extract_executable_and_time")
    ):
        return False
    if getattr(cls.get, "_crater_infer", False):
        return True
    original = cls.get

    def get(self, key):
        value = original(self, key)
        if value is None:
            return None
        try:
            data = cc.decompress_executable(value)
            cc.extract_executable_and_time(data)
        except Exception:  # noqa: BLE001  (damaged: drop it, compile again)
            for suffix in ("-cache", "-atime"):
                try:
                    (Path(self.path) / f"{key}{suffix}").unlink(missing_ok=True)
                except OSError:
                    pass
            return None
        return value

    get._crater_infer = True  # type: ignore[attr-defined]
    cls.get = get
    return True


def guide_sites(guide) -> list[str]:
    """The latent sites of an initialised NumPyro ``AutoContinuous`` guide, in the order
    in which its latent vector packs them."""
    return list(guide._init_locs)
