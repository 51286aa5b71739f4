"""The impact as one typed object: the drop, its energy and the bed, as SI arrays."""

from typing import Any, NamedTuple

from ._arrays import f64, jnp


class Impact(NamedTuple):
    """One impact, or many (arrays that broadcast), in SI units.

    A JAX pytree (a named tuple), so it passes through ``jit``, ``vmap`` and ``grad``.

    E [J], D [m], rho [kg/m^3], sigma [N/m], eta [Pa s] describe the drop;
    d_grain [m], rho_grain [kg/m^3] and phi (packing fraction) the bed. A configuration
    (liquid, bed, drop size) without an energy, as the E* solve takes it, has ``E=None``.
    """

    # arrays of any kind (NumPy, JAX, a tracer), or None where a field is not given
    E: Any
    D: Any
    rho: Any
    sigma: Any
    eta: Any
    d_grain: Any
    rho_grain: Any
    phi: Any

    @classmethod
    def of(cls, **fields) -> "Impact":
        """An impact from keyword fields (missing ones None), each as a float64 array."""
        return cls(**{k: None if fields.get(k) is None else f64(fields[k]) for k in cls._fields})

    def take(self, index) -> "Impact":
        """The impacts at ``index`` (every field that is an array)."""
        return Impact(*(None if v is None else jnp.asarray(v)[index] for v in self))


FIELDS = Impact._fields
