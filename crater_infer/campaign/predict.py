"""Predict the imprint of one impact from the laws at given constants."""

import math

import jax
import numpy as np

from .. import physics as ph
from ..errors import InputError
from .materials import Grain, Liquid
from .schema import PLAUSIBLE, implausible, si_unit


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


EXAMPLES = {"D": "3.1mm", "E": "60uJ", "U": "2.5m/s", "h": "50cm"}


def check_plausible(name, value):
    """Refuse a value the campaign reader would refuse (almost surely a unit slip)."""
    reason = implausible(name, value)
    if reason:
        raise InputError(
            f"--{name} {value:.12g} {si_unit(name)} is {reason}; almost surely a unit slip "
            f"(bare numbers are SI): give the unit, e.g. --{name} {EXAMPLES[name]}"
        )


def _check_constants(p, law: ph.Law):
    """The constants inside their priors' support, as a simulation's are: positive where
    the prior is (log-normal, half-normal), inside a uniform prior's range."""
    from .simulate import POSITIVE_PRIORS

    bad = [n for n, v in p.items() if not math.isfinite(v)]
    if bad:
        raise InputError(f"--{bad[0].replace('_', '-')} must be a finite number")
    positive = [n for n, spec in law.params.items() if spec.prior["dist"] in POSITIVE_PRIORS]
    for name in (*positive, "alpha", "C1", "C2", "A"):
        if not p[name] > 0:
            raise InputError(f"--{name.replace('_', '-')} must be positive (got {p[name]:g})")
    for name, spec in law.params.items():
        prior = spec.prior
        if prior["dist"] == "uniform" and not prior["low"] <= p[name] <= prior["high"]:
            raise InputError(
                f"--{name.replace('_', '-')} {p[name]:g} lies outside {name}'s prior, uniform "
                f"on [{prior['low']:g}, {prior['high']:g}]; choose a value inside it"
            )
    if not 0 < p["phi_c"] < 1:
        raise InputError(
            f"--phi-c {p['phi_c']:g} is not a packing fraction; it must lie in (0, 1) "
            "(random loose to close packing: 0.50 to 0.64)"
        )


_FORWARD: dict = {}


def _forward(law):
    """One compiled pass for a law: ln D_c, E* (and whether it exists), ln D_g.

    Compiled once (and kept by JAX's persistent cache on the command line), rather than
    dispatched operation by operation.
    """
    if _FORWARD.get(law.name, (None,))[0] is not law:

        def forward(p, impact, width):
            log_Dc = law.log_diameter(p, impact)
            jam = ph.jamming_energy(law, {n: p[n] for n in law.params}, impact, p["A"], p["phi_c"])
            log_dg = ph.log_residue_diameter_from_log(
                impact.D,
                log_Dc,
                impact.d_grain,
                impact.rho,
                impact.rho_grain,
                impact.sigma,
                p["C1"],
                p["C2"],
                width,
            )
            return log_Dc, jam.E_star, jam.ok, log_dg

        _FORWARD[law.name] = (law, jax.jit(forward))
    return _FORWARD[law.name][1]


def release_height(U, D, rho):
    """The release height giving U with air drag, or None where free fall never reaches U
    (faster than the drop's terminal velocity)."""
    h = float(ph.height_from_velocity(U, D, rho))
    return h if math.isfinite(h) else None


def checked_impact(liquid: Liquid, D: float, *, E=None, U=None, h=None) -> tuple[float, float]:
    """(E, U) of one new impact, each given value positive, finite and plausible for a drop
    impact, and the speed it gives too: the one check of an impact to predict, with or
    without a fit."""
    if D is None or not (D > 0 and math.isfinite(D)):
        raise InputError(f"D must be a positive, finite drop diameter (got {D})")
    for name, v in (("D", D), ("E", E), ("U", U), ("h", h)):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise InputError(f"{name} must be positive and finite (got {v})")
        if v is not None:
            check_plausible(name, v)
    E, U = impact_kinematics(D, liquid.rho, E=E, U=U, h=h)
    if implausible("U", U):  # an energy no drop of this size and liquid reaches
        raise InputError(
            f"--E {E:.12g} J gives a {D * 1e3:g} mm {liquid.name} drop U = {U:.3g} m/s, "
            f"implausible for a drop impact ({PLAUSIBLE['U'][0]:g} to {PLAUSIBLE['U'][1]:g} "
            "m/s); check the energy's unit (e.g. 60uJ)"
        )
    return E, U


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
    the_law = ph.get_law(law)
    p = law_parameters(the_law, params)
    _check_constants(p, the_law)
    if not (width > 0 and math.isfinite(width)):
        raise InputError(f"--width must be a positive, finite number (got {width:g})")
    E, U = checked_impact(liquid, D, E=E, U=U, h=h)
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
    log_Dc, solved, ok, log_dg = (
        np.asarray(v) for v in _forward(the_law)({k: float(v) for k, v in p.items()}, impact, width)
    )
    Dc = float(np.exp(log_Dc))
    if implausible("Dc", Dc):
        given = ", ".join(f"{k}={v:g}" for k, v in (params or {}).items())
        raise InputError(
            f"the constants ({given or 'the defaults'}) give D_c = {Dc:.3g} m for this impact, "
            "no crater a drop makes; check them"
        )
    E_star = float(solved) if bool(ok) else None
    marble = E_star is not None and E < E_star
    Dg = float(np.exp(log_dg)) if marble else None
    return {
        "liquid": liquid.name,
        "grain": grain.name,
        "law": the_law.name,
        "params": {n: float(p[n]) for n in (*the_law.params, *ph.SHARED_CONSTANTS)},
        "D": float(D),
        "E": E,
        "U": U,
        "h": release_height(U, D, liquid.rho),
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
