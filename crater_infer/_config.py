"""The one place where crater_infer sets JAX's global configuration."""

import jax


def enable_x64() -> None:
    """Switch JAX to float64 (crater_infer computes in double precision)."""
    jax.config.update("jax_enable_x64", True)


def enable_compilation_cache(path=None) -> None:
    """Keep JAX's compiled programs on disk, so a repeated fit skips compilation.

    The folder is ``path``, else ``$CRATER_INFER_JAX_CACHE``, else
    ``~/.cache/crater_infer/jax``; ``CRATER_INFER_JAX_CACHE=off`` disables the cache.
    """
    import os
    from pathlib import Path

    path = (
        path
        or os.environ.get("CRATER_INFER_JAX_CACHE")
        or Path.home() / ".cache" / "crater_infer" / "jax"
    )
    if str(path) == "off":
        return
    jax.config.update("jax_compilation_cache_dir", str(path))
    # every program, however small: the command line's eager steps (kinematics, the
    # Laplace algebra) cost about 20 ms each to compile and a millisecond to load
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
