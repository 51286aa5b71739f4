"""Input handling shared by the physics functions: float64 or a clear refusal.

JAX is imported on first use, not with the physics layer: reading and checking a campaign
(``crater-infer validate``) computes its kinematics in NumPy and never needs it.
"""

import importlib
import sys

import numpy as np


class _OnFirstUse:
    """A module imported when one of its attributes is first read."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr):
        value = getattr(importlib.import_module(self._name), attr)
        setattr(self, attr, value)  # read once, then a plain attribute
        return value

    def __repr__(self) -> str:
        return f"<{self._name}, imported on first use>"


jax = _OnFirstUse("jax")
jnp = _OnFirstUse("jax.numpy")


def namespace(*xs):
    """NumPy for NumPy arrays and numbers, ``jax.numpy`` where any input is a JAX array or
    a tracer: the loader and the tables compute without compiling, the model as before."""
    if "jax" not in sys.modules:  # no JAX array can exist yet
        return np
    return jnp if any(isinstance(x, jax.Array) for x in xs) else np


def f64(*xs):
    """Return the inputs as float64 arrays: NumPy's for NumPy inputs, JAX's where any is one.

    float32 (or lower) inputs are promoted, so the computation itself always runs in
    float64. If JAX's float64 mode is off, the values would silently be truncated to
    float32, so that case is refused.
    """
    # (JAX not imported yet computes in float64 once it is: enable_x64 set its environment)
    if "jax" in sys.modules and not jax.config.jax_enable_x64:
        raise RuntimeError(
            "crater_infer computes in float64 but JAX's float64 mode is off; "
            "call crater_infer.enable_x64() (or import crater_infer before using jax)"
        )
    xp = namespace(*xs)
    out = tuple(xp.asarray(x, dtype=xp.float64) for x in xs)
    return out[0] if len(out) == 1 else out
