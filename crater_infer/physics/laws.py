"""The crater-diameter laws: one record per law, the single source of truth.

A record holds the law's name, its ``log_diameter(p, impact)`` (ln D_c with D_c in metres, from
``p``, a mapping of the law's parameter names to values, and an :class:`Impact`), and for
each parameter its prior (with the reason for it), a default value for simulation and
prediction, and whether that value is published; it names the prefactor that partial
pooling varies, and the reference. Everything else (the command line's flags, the
simulator's defaults, the priors, pooling, the README's table, the tests) is derived from
these records. The name is the same in Python, on the command line, in JSON and NetCDF.

Priors are plain data here, in the form of ``campaign.toml``'s ``[priors]`` table; the
models layer turns them into distributions. User laws are added with
:func:`crater_infer.register_law`, which checks them before they enter :data:`LAWS`.
"""

import contextlib
import contextvars
import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from ..errors import InputError
from . import diameter as _d
from ._arrays import jnp
from .impact import Impact

SHIPPED = "crater_infer"  # the origin of the package's own laws


@dataclass(frozen=True)
class Param:
    """One parameter of a law: its prior, its default value, whether that is published."""

    prior: Mapping
    default: float
    published: bool = False  # a published value: predict uses it without being told


@dataclass(frozen=True)
class Law:
    """A crater-diameter law: ``log_diameter(p, impact)`` returns ln D_c [ln m]."""

    name: str
    log_diameter: Callable = field(repr=False)
    params: Mapping[str, Param] = field(repr=False)
    prefactor: str | None = None  # the parameter that partial pooling varies, if any
    reference: str = ""
    formula: str = ""
    origin: str = SHIPPED  # SHIPPED, "python", or the path of a campaign's laws file

    @property
    def param_names(self) -> tuple[str, ...]:
        """The law's parameter names, in order."""
        return tuple(self.params)

    def crater_diameter(self, params, impact: Impact):
        """D_c [m] at ``impact``."""
        return jnp.exp(self.log_diameter(params, impact))


LAWS: dict[str, Law] = {}
"""Every registered law by name: the shipped ones, then any registered by the user."""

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

PAPER_AS_WRITTEN = {
    "C": ("1.74", "0.15"),
    "beta": ("0.17", "0.01"),
    "alpha": ("0.20", "0.01"),
    "C1": ("1.1", None),
    "C2": ("1.55", "0.15"),
    "A": ("1.19", "0.22"),
    "phi_c": ("0.55", None),  # "phi_c approx 0.55", taken from refs. 25, 26
}
"""The seed paper's constants as it writes them: (value, uncertainty or None), digits kept."""

SHARED_CONSTANTS = ("alpha", "C1", "C2", "A", "phi_c")
"""Constants of the depth, residue and jamming models, shared by every law."""


def get_law(name: str) -> Law:
    """The law called ``name``; an :class:`InputError` listing the names otherwise."""
    try:
        return LAWS[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), list(LAWS), n=2, cutoff=0.6)
        hint = f" (did you mean {' or '.join(close)}?)" if close else ""
        raise InputError(f"unknown law {name!r}{hint}; choose one of {', '.join(LAWS)}") from None


_ORIGIN = contextvars.ContextVar("law_origin", default="python")
_NAMED: contextvars.ContextVar[set | None] = contextvars.ContextVar(
    "names_registered", default=None
)  # the names registered in this file's run


@contextlib.contextmanager
def registering_from(origin: str):
    """Laws registered inside this block record ``origin`` (a campaign's laws file)."""
    token, named = _ORIGIN.set(origin), _NAMED.set(set())
    try:
        yield
    finally:
        _ORIGIN.reset(token)
        _NAMED.reset(named)


def note_registered(kind: str, name: str) -> None:
    """Refuse a law or observable that one run of a campaign's laws file registers twice
    (the second would silently replace the first)."""
    named = _NAMED.get()
    if named is None:
        return
    if (kind, name) in named:
        raise InputError(
            f"the {kind} {name!r} is registered twice in this file; give each {kind} one "
            "register call (or another name)"
        )
    named.add((kind, name))


def current_origin() -> str:
    """Where laws registered now come from (``python`` unless inside :func:`registering_from`)."""
    return _ORIGIN.get()


def same_origin(a: str, b: str) -> bool:
    """Whether two laws come from one campaign file, or from two files alike byte for byte
    (the sessions of one lab, each with its copy of laws.py)."""
    if a in ("python", SHIPPED) or b in ("python", SHIPPED):
        return False
    if a == b:
        return True
    try:
        with open(a, "rb") as fa, open(b, "rb") as fb:
            return fa.read() == fb.read()
    except OSError:
        return False


def add_law(law: Law, replace: bool = False) -> Law:
    """Put a checked record into :data:`LAWS` (``register_law`` checks it first).

    A name that exists is refused unless ``replace`` or the law comes again from the same
    campaign file (a campaign loaded twice in one session).
    """
    note_registered("law", law.name)
    old = LAWS.get(law.name)
    if old is not None and old.origin == SHIPPED and law.origin not in (SHIPPED, "python"):
        raise InputError(
            f"the campaign's laws file may not replace the shipped law {law.name!r} (results "
            f"would still say {law.name!r}); give its law another name, e.g. {law.name}-lab"
        )
    if old is not None and not replace and not same_origin(old.origin, law.origin):
        where = "shipped with crater_infer" if old.origin == SHIPPED else f"from {old.origin}"
        raise InputError(
            f"a law called {law.name!r} exists ({where}); choose another name, "
            "or pass replace=True to replace it"
        )
    LAWS[law.name] = law
    return law


def densities(law: Law) -> str:
    """Which density the law's D_c depends on at a given impact energy, read from the law
    itself (its gradient in ρ and ρ_g at a water drop on glass beads): ``ρ (liquid)``,
    ``ρ_g (bed)``, both or none."""
    import jax

    x = Impact.of(
        E=1e-5,
        D=3.1e-3,
        rho=998.2,
        sigma=0.0727,
        eta=1.0e-3,
        d_grain=9e-5,
        rho_grain=2520.0,
        phi=0.6,
    )
    p = {n: jnp.asarray(q.default, dtype=jnp.float64) for n, q in law.params.items()}

    def log_dc(rho, rho_grain):
        return jnp.sum(law.log_diameter(p, x._replace(rho=rho, rho_grain=rho_grain)))

    g = jax.grad(log_dc, argnums=(0, 1))(x.rho, x.rho_grain)
    elasticity = (float(jnp.sum(g[0] * x.rho)), float(jnp.sum(g[1] * x.rho_grain)))
    # d ln D_c / d ln ρ: a density that cancels (sh-derived's ρ) leaves rounding alone
    used = [n for n, e in zip(("ρ (liquid)", "ρ_g (bed)"), elasticity) if abs(e) > 1e-9]
    return " and ".join(used) or "none"


def law_table() -> str:
    """The shipped laws as a Markdown table (the README's, which a test keeps in step)."""
    rows = [
        "| law | D_c | density | parameters: default; prior | pooled prefactor | reference |",
        "|---|---|---|---|---|---|",
    ]
    for law in LAWS.values():
        if law.origin != SHIPPED:
            continue
        params = "; ".join(
            f"`{n}` = {p.default:g}{' (published)' if p.published else ''}, {prior_text(p.prior)}"
            for n, p in law.params.items()
        )
        rows.append(
            f"| `{law.name}` | {law.formula} | {densities(law)} | {params} | "
            f"{'`' + law.prefactor + '`' if law.prefactor else '-'} | {law.reference} |"
        )
    return "\n".join(rows)


def prior_text(spec: Mapping) -> str:
    """A prior as a short formula, e.g. ``lognormal(0.588, 0.5)``."""
    args = ", ".join(f"{v:.3g}" for k, v in spec.items() if k not in ("dist", "reason"))
    return f"{spec['dist']}({args})"


def _prior(dist, reason, **args):
    return {"dist": dist, **args, "reason": reason}


_C = Param(
    _prior(
        "lognormal",
        "order-one prefactor of pi-group scaling (dry sand 1.68, derived value 1.86)",
        loc=math.log(1.8),
        scale=0.5,
    ),
    1.74,
    True,
)
_BETA = Param(
    _prior(
        "uniform",
        "between the momentum (1/7) and energy (1/4) scaling limits, as in planetary "
        "cratering (beta = mu/(2+mu), 1/3 < mu < 2/3)",
        low=1 / 7,
        high=1 / 4,
    ),
    0.17,
    True,
)
ALPHA_PRIOR = _prior(
    "uniform", "below the angle-of-repose bound tan(26 deg)/2 = 0.24", low=0.0, high=0.2439
)
_SPREADING_K = Param(
    _prior(
        "lognormal",
        "crater diameter of the order of the maximal spreading diameter",
        loc=0.0,
        scale=0.5,
    ),
    0.9,
)

for _law in (
    Law(
        "sh",
        lambda p, x: _d.log_crater_diameter_sh(x.E, x.D, x.rho, p["C"], p["beta"]),
        {"C": _C, "beta": _BETA},
        prefactor="C",
        reference="Holsapple 1993; seed paper Eq. 1",
        formula="C (ρg)^−β D^(1−4β) E^β",
    ),
    Law(
        "sh-free",
        lambda p, x: _d.log_crater_diameter_sh_free(x.E, x.D, x.rho, p["C"], p["beta"], p["gamma"]),
        {
            "C": _C,
            "beta": _BETA,
            "gamma": Param(
                _prior(
                    "normal",
                    "centred on 1 - 4 beta at beta = 0.17; wide, to test that relation",
                    loc=0.32,
                    scale=0.2,
                ),
                0.32,
            ),
        },
        prefactor="C",
        reference="Holsapple 1993, with a free drop-size exponent",
        formula="C (ρg)^−β D^γ E^β",
    ),
    Law(
        "sh-derived",
        lambda p, x: _d.log_crater_diameter_sh_derived(
            x.E, x.D, x.rho, p["alpha"], x.phi, x.rho_grain
        ),
        {"alpha": Param(ALPHA_PRIOR, 0.20, True)},
        prefactor=None,
        reference="seed paper Eq. 2 (energy partition)",
        formula="S-H with β = 1/6, C = (π/8 α² φ ρ_g/ρ)^(−1/6)",
    ),
    Law(
        "quarter",
        lambda p, x: _d.log_crater_diameter_quarter(x.E, x.rho_grain, p["K"]),
        {
            "K": Param(
                _prior(
                    "lognormal",
                    "order-one prefactor of the 1/4-power energy law",
                    loc=math.log(1.5),
                    scale=0.7,
                ),
                1.6,
            )
        },
        prefactor="K",
        reference="Uehara et al. 2003",
        formula="K (E / (ρ_g g))^(1/4)",
    ),
    Law(
        "spreading",
        lambda p, x: _d.log_crater_diameter_spreading(x.E, x.D, x.rho, x.sigma, x.eta, p["k"]),
        {"k": _SPREADING_K},
        prefactor="k",
        reference="Laan et al. 2014",
        formula="k D_max(We, Re)",
    ),
    Law(
        "spreading-clanet",
        lambda p, x: _d.log_crater_diameter_spreading_clanet(x.E, x.D, x.rho, x.sigma, p["k"]),
        {"k": _SPREADING_K},
        prefactor="k",
        reference="Clanet et al. 2004",
        formula="0.9 k D We^(1/4)",
    ),
    Law(
        "power-e",
        lambda p, x: _d.log_crater_diameter_power_e(x.E, p["K"], p["b"]),
        {
            "K": Param(
                _prior(
                    "lognormal",
                    "crater diameter in metres at E = 1 J (Dc ~ 1 cm at 1e-4 J)",
                    loc=math.log(0.05),
                    scale=1.5,
                ),
                0.05,
            ),
            "b": Param(
                _prior(
                    "uniform",
                    "a positive exponent below 1/2 (the 1/4 and S-H laws lie inside)",
                    low=0.0,
                    high=0.5,
                ),
                0.17,
            ),
        },
        prefactor="K",
        reference="Nefzaoui & Skurtys 2012 (b = 0.18)",
        formula="K (E / 1 J)^b, K in m",
    ),
):
    add_law(_law)
del _law
