"""The laws' curves at any posterior draws and impacts: one compiled program per law.

Predictions, the paper's figures and the report evaluate a law at posterior draws over
new configurations, each time a different number of draws and impacts. Flattened to
(draw, impact) pairs and cut into blocks of ``BLOCK`` pairs (the last padded), every call
has the same shapes: each law compiles its curves once, whatever the figure or plan, and
a shipped law's program is kept across processes (:mod:`crater_infer.inference.program_store`).
"""

import jax
import jax.numpy as jnp
import numpy as np

from .. import physics as ph
from .program_store import Program
from .transforms import over_rows

BLOCK = 8192  # (draw, impact) pairs per call
_PROGRAMS: dict = {}


def _program(law, names, need, jammed, width) -> Program:
    key = (law.name, names, need, jammed, width)
    hit = _PROGRAMS.get(key)
    if hit is not None and hit[0] is law:  # (a user law registered again is traced anew)
        return hit[1]

    def curves(p, x):
        out = ph.log_observables(law, p, x, need=need, width=width) if need else {}
        if jammed:
            out["Estar"], out["Estar_ok"] = ph.log_transition_energy(law, p, x)
        return out

    pair = jax.ShapeDtypeStruct((BLOCK,), jnp.float64)
    example = ({n: pair for n in names}, ph.Impact(*(pair,) * len(ph.impact.FIELDS)))
    shipped = law.origin == ph.laws.SHIPPED
    store = f"curves|{law.name}|{names}|{need}|{jammed}|{width!r}" if shipped else None
    program = Program(curves, example, store, name=f"curves-{law.name}")
    _PROGRAMS[key] = (law, program)
    return program


def law_curves(law, params, x, need=(), jammed=False, width=ph.MARBLE_WIDTH) -> dict:
    """The log (SI) of each size in ``need`` and, if ``jammed``, log E* (``"Estar"``) and
    whether it was found (``"Estar_ok"``), at every (draw, impact): arrays (draws, impacts).

    ``params``: each constant's draws, (draws,) or (draws, impacts) (a pooled prefactor);
    ``x``: an :class:`Impact` of (impacts,) arrays or numbers, broadcast (an energy of None
    where only E* is wanted). NumPy in, NumPy out.
    """
    need = tuple(need)
    names = tuple(sorted(params))
    s = np.shape(params[names[0]])[0]
    (n,) = np.broadcast_shapes(*(np.shape(f) for f in x if f is not None), (1,))
    draw, impact = np.divmod(np.arange(s * n), n)
    flat = {}
    for k in names:
        v = np.asarray(params[k], dtype=np.float64)
        flat[k] = v[draw] if v.ndim == 1 else np.broadcast_to(v, (s, n))[draw, impact]
    fields = [
        np.ones(n) if f is None else np.broadcast_to(np.asarray(f, dtype=np.float64), (n,))
        for f in x
    ]
    fields = [f[impact] for f in fields]
    program = _program(law, names, need, jammed, float(width))
    out = over_rows(
        program,
        s * n,
        BLOCK,
        lambda idx: ({k: v[idx] for k, v in flat.items()}, ph.Impact(*(f[idx] for f in fields))),
    )
    return {k: v.reshape(s, n) for k, v in out.items()}


def transition_energy(law, params, x) -> np.ndarray:
    """E* [J] at every (draw, impact) from :func:`law_curves` (``inf`` where none exists)."""
    log_e = law_curves(law, params, x, jammed=True)
    return np.where(log_e["Estar_ok"], np.exp(log_e["Estar"]), np.inf)
