"""Input handling shared by the physics functions: float64 or a clear refusal."""

import jax
import jax.numpy as jnp
import numpy as np


def namespace(*xs):
    """NumPy for NumPy arrays and numbers, ``jax.numpy`` where any input is a JAX array or
    a tracer: the loader and the tables compute without compiling, the model as before."""
    return jnp if any(isinstance(x, jax.Array) for x in xs) else np


def f64(*xs):
    """Return the inputs as float64 JAX arrays.

    float32 (or lower) inputs are promoted, so the computation itself always runs in
    float64. If JAX's float64 mode is off, the values would silently be truncated to
    float32, so that case is refused.
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "crater_infer computes in float64 but JAX's float64 mode is off; "
            "call crater_infer.enable_x64() (or import crater_infer before using jax)"
        )
    xp = namespace(*xs)
    out = tuple(xp.asarray(x, dtype=xp.float64) for x in xs)
    return out[0] if len(out) == 1 else out
