"""The one place where crater_infer sets JAX's global configuration."""

import jax


def enable_x64() -> None:
    """Switch JAX to float64 (crater_infer computes in double precision)."""
    jax.config.update("jax_enable_x64", True)
