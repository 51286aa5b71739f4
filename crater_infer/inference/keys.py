"""JAX's PRNG keys computed in NumPy, bit for bit: ``PRNGKey(seed)`` and
``random.split(key, n)`` (the Threefry-2x32 hash, as ``jax._src.random.threefry2x32``
writes it with partitionable splits, JAX's default), without compiling a program for
each in every process. A test holds them equal to JAX's."""

import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotl(x, r):
    return (x << np.uint32(r)) | (x >> np.uint32(32 - r))


def threefry2x32(k1, k2, x1, x2):
    """The Threefry-2x32 hash of counters ``(x1, x2)`` under the key ``(k1, k2)``."""
    with np.errstate(over="ignore"):
        k1, k2 = np.uint32(k1), np.uint32(k2)
        ks = [k1, k2, k1 ^ k2 ^ np.uint32(0x1BD11BDA)]
        x = [np.asarray(x1, np.uint32) + ks[0], np.asarray(x2, np.uint32) + ks[1]]
        for i in range(5):
            for r in _ROTATIONS[i % 2]:
                x[0] = x[0] + x[1]
                x[1] = _rotl(x[1], r)
                x[1] = x[0] ^ x[1]
            x = [x[0] + ks[(i + 1) % 3], x[1] + ks[(i + 2) % 3] + np.uint32(i + 1)]
    return x[0], x[1]


def generator(key) -> np.random.Generator:
    """NumPy's generator seeded by a PRNG key's words: new draws from a key, nothing to
    compile."""
    return np.random.default_rng(np.asarray(key, dtype=np.uint32).ravel())


def prng_key(seed: int) -> np.ndarray:
    """``jax.random.PRNGKey(seed)`` (a 64-bit seed as its two 32-bit words)."""
    seed = int(seed)
    return np.array([(seed >> 32) & 0xFFFFFFFF, seed & 0xFFFFFFFF], dtype=np.uint32)


def split(key, n: int) -> np.ndarray:
    """``jax.random.split(key, n)``: ``n`` keys, shape (n, 2)."""
    key = np.asarray(key, dtype=np.uint32)
    count = np.arange(n, dtype=np.uint64)
    hi, lo = (count >> np.uint64(32)).astype(np.uint32), count.astype(np.uint32)
    b1, b2 = threefry2x32(key[0], key[1], hi, lo)
    return np.stack([b1, b2], axis=-1)
