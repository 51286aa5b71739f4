"""The crater-diameter laws by their stable names, with one calling convention.

Every law is ``law.log_dc(params, E, D, rho, sigma, eta, rho_grain, phi)`` with
``params`` a mapping of the law's parameter names to values; the name is the same in
Python, on the command line, in JSON and in NetCDF.
"""

from collections.abc import Callable
from dataclasses import dataclass

import jax.numpy as jnp

from . import diameter as _d


@dataclass(frozen=True)
class Law:
    """A crater-diameter law: its name, parameters, and log D_c function."""

    name: str
    params: tuple[str, ...]
    log_dc: Callable
    summary: str

    def crater_diameter(self, params, E, D, rho, sigma, eta, rho_grain, phi):
        """D_c [m] at the given impact."""
        return jnp.exp(self.log_dc(params, E, D, rho, sigma, eta, rho_grain, phi))


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law(
            "sh",
            ("C", "beta"),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_sh(
                E, D, rho, p["C"], p["beta"]
            ),
            "Schmidt-Holsapple, D_c = C (rho g)^-beta D^(1-4 beta) E^beta",
        ),
        Law(
            "sh-free",
            ("C", "beta", "gamma"),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_sh_free(
                E, D, rho, p["C"], p["beta"], p["gamma"]
            ),
            "Schmidt-Holsapple with free gamma, D_c = C (rho g)^-beta D^gamma E^beta",
        ),
        Law(
            "sh-derived",
            ("alpha",),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_sh_derived(
                E, D, rho, p["alpha"], phi, rho_g
            ),
            "S-H from energy partition, beta = 1/6, C = (pi/8 alpha^2 phi rho_g/rho)^(-1/6)",
        ),
        Law(
            "quarter",
            ("K",),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_quarter(
                E, rho_g, p["K"]
            ),
            "1/4-power energy law, D_c = K (E / (rho_g g))^(1/4)",
        ),
        Law(
            "spreading",
            ("k",),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_spreading(
                E, D, rho, sigma, eta, p["k"]
            ),
            "spreading diameter (Laan et al. 2014), D_c = k D_max(We, Re)",
        ),
        Law(
            "spreading-clanet",
            ("k",),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_spreading_clanet(
                E, D, rho, sigma, p["k"]
            ),
            "spreading diameter (Clanet et al. 2004), D_c = 0.9 k D We^(1/4)",
        ),
        Law(
            "power-e",
            ("K", "b"),
            lambda p, E, D, rho, sigma, eta, rho_g, phi: _d.log_crater_diameter_power_e(
                E, p["K"], p["b"]
            ),
            "free power law in E, D_c = K (E / 1 J)^b",
        ),
    )
}

PAPER_CONSTANTS = {
    "C": 1.74,
    "beta": 0.17,
    "alpha": 0.20,
    "C1": 1.1,
    "C2": 1.55,
    "A": 1.19,
    "phi_c": 0.55,
}
"""The seed paper's fitted constants (Zhao et al. 2015)."""


def get_law(name: str) -> Law:
    """The law called ``name``; a clear ``KeyError`` listing the names otherwise."""
    try:
        return LAWS[name]
    except KeyError:
        raise KeyError(f"unknown law {name!r}; choose one of {', '.join(LAWS)}") from None
