"""Predict the imprint of one impact from the laws at given constants."""

import math

import numpy as np

from .. import physics as ph
from ..errors import InputError
from .materials import Grain, Liquid


def impact_kinematics(D, rho, E=None, U=None, h=None):
    """(E, U) of an impact given exactly one of E [J], U [m/s], or release height h [m]."""
    given = [name for name, v in (("E", E), ("U", U), ("h", h)) if v is not None]
    if len(given) != 1:
        raise InputError(f"give exactly one of E, U or h (got {', '.join(given) or 'none'})")
    if h is not None:
        U = float(ph.velocity_from_height(h, D, rho))
    if U is not None:
        E = float(ph.impact_energy(U, D, rho))
    else:
        U = float(ph.velocity_from_energy(E, D, rho))
    return float(E), float(U)


def law_parameters(law: ph.Law, overrides=None) -> dict:
    """The law's published values and the paper's shared constants, replaced by ``overrides``.

    A parameter without a published value (the rival laws' constants) must be given.
    """
    params = {n: ph.PAPER_CONSTANTS[n] for n in ph.SHARED_CONSTANTS}
    params |= {n: p.default for n, p in law.params.items() if p.published}
    params |= overrides or {}
    missing = [n for n in law.params if n not in params]
    if missing:
        raise InputError(
            f"law {law.name!r} has no published value for {', '.join(missing)}; give "
            + " and ".join(
                f"--{n.replace('_', '-')} (e.g. {law.params[n].default:g})" for n in missing
            )
        )
    return params


def predict_impact(
    liquid: Liquid,
    grain: Grain,
    D: float,
    *,
    E=None,
    U=None,
    h=None,
    law: str = "sh",
    params=None,
    width: float = ph.MARBLE_WIDTH,
) -> dict:
    """Predicted crater, residue, transition energy and dimensionless groups (SI values).

    ``params`` overrides the seed paper's constants (C, beta, alpha, C1, C2, A, phi_c)
    and supplies those of the rival laws (gamma, K, k, b, and those of any registered law).
    """
    if not (D > 0 and math.isfinite(D)):
        raise InputError(f"D must be a positive, finite drop diameter (got {D})")
    for name, v in (("E", E), ("U", U), ("h", h)):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise InputError(f"{name} must be positive and finite (got {v})")
    the_law = ph.get_law(law)
    p = law_parameters(the_law, params)
    E, U = impact_kinematics(D, liquid.rho, E=E, U=U, h=h)
    impact = ph.Impact.of(
        E=E,
        D=D,
        rho=liquid.rho,
        sigma=liquid.sigma,
        eta=liquid.eta,
        d_grain=grain.d_grain,
        rho_grain=grain.rho_grain,
        phi=grain.phi,
    )
    Dc = float(the_law.crater_diameter(p, impact))
    jam = ph.jamming_energy(the_law, {n: p[n] for n in the_law.params}, impact, p["A"], p["phi_c"])
    E_star = float(jam.E_star) if bool(jam.ok) else None
    marble = E_star is not None and E < E_star
    Dg = (
        float(
            np.exp(
                ph.log_residue_diameter(
                    D,
                    Dc,
                    grain.d_grain,
                    liquid.rho,
                    grain.rho_grain,
                    liquid.sigma,
                    p["C1"],
                    p["C2"],
                    width,
                )
            )
        )
        if marble
        else None
    )
    return {
        "liquid": liquid.name,
        "grain": grain.name,
        "law": the_law.name,
        "params": {n: float(p[n]) for n in (*the_law.params, *ph.SHARED_CONSTANTS)},
        "D": float(D),
        "E": E,
        "U": U,
        "h": float(ph.height_from_velocity(U, D, liquid.rho)),
        "Dc": Dc,
        "dc": float(ph.crater_depth(Dc, p["alpha"])),
        "Dg": Dg,
        "Estar": E_star,
        "regime": "marble" if marble else "above-Estar",
        "f": float(ph.energy_conversion(D, Dc)),
        "We": float(ph.weber(U, D, liquid.rho, liquid.sigma)),
        "Re": float(ph.reynolds(U, D, liquid.rho, liquid.eta)),
        "Fr_inv": float(ph.inverse_froude(U, D)),
        "Pi": float(ph.pi_group(E, D, liquid.rho)),
    }
