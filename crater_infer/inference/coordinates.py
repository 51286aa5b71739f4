"""NUTS's own coordinates for a partially pooled model: the same posterior, a better shape.

With partial pooling the constant of group g is ``C exp(tau z_g)`` (non-centred). A lab's
few sessions (or liquids, beds) each hold many impacts, so the data pin every group's
constant, and with it ``log C + tau mean(z)``; ``C`` alone is known only to about
``tau / sqrt(G)``. In the model's coordinates (log C, z, log tau) the posterior is then a
ridge that narrows and turns as tau changes: a funnel, which NUTS in a fixed metric crosses
with hundreds of leapfrog steps and divergences (on a three-session campaign, 13 divergent
transitions and 135 steps per iteration).

NUTS therefore moves in ``a = log C + sum_g tau_g mean(z_g)`` in place of ``log C`` (the
other coordinates kept). The map is a shear with unit Jacobian, so the potential is the
model's, unchanged, at the mapped point: the posterior is exactly the model's, only its
parametrisation for the sampler differs (the same three-session campaign: no divergence,
17 steps per iteration). The draws are mapped back before anything else reads them.

A pooled measurement scale of D_c (``--pool session:Dc``) trades with the prefactor in the
same way on every D_c, and is sheared alike. The shear applies where the prefactor's and
every spread's unconstrained coordinate is their logarithm (log-normal or half-normal
priors, the defaults); elsewhere NUTS keeps the model's coordinates.
"""

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .. import physics as ph
from .pointwise import sites

_LOG_SCALE = ("lognormal", "halfnormal")  # priors whose unconstrained coordinate is the log


@dataclass(frozen=True)
class Shear:
    """``a = log C + sum_g tau_g mean(z_g)``: the prefactor's index in the flat vector and,
    per pooled label, the index of its log tau and the slice of its offsets ``z``."""

    pre: int
    groups: tuple  # ((index of log tau, slice of z), ...)

    @classmethod
    def of(cls, compiled_model) -> "Shear | None":
        """The shear of a compiled model (its ``Transforms``), or None where there is none
        to apply (no pooling, or priors whose coordinates are not logarithms)."""
        spec, priors = compiled_model.spec, compiled_model.priors
        if spec is None:
            return None
        # the prefactor's groups, and the groups of a measurement scale of D_c, which trades
        # with the prefactor the same way on every D_c
        pooled = [(f"tau_{g}", f"z_{g}") for g in spec.pool]
        pooled += [
            (f"tau_scale_{k}", f"z_scale_{k}") for k, _, n in spec.scale_pools() if "Dc" in n
        ]
        pre = ph.get_law(spec.law).prefactor
        if not pooled or pre is None:
            return None
        at = sites(compiled_model.z)
        names = [pre, *(tau for tau, _ in pooled)]
        if any(n not in at or priors.get(n, {}).get("dist") not in _LOG_SCALE for n in names):
            return None
        groups = tuple((at[tau][0].start, at[z][0]) for tau, z in pooled)
        return cls(at[pre][0].start, groups)

    def _offset(self, v, xp):
        return sum(xp.exp(v[..., t]) * xp.mean(v[..., z], axis=-1) for t, z in self.groups)

    def to_model(self, v):
        """The model's flat coordinates of NUTS's (JAX or NumPy arrays, (..., d))."""
        if isinstance(v, np.ndarray):
            v = v.copy()
            v[..., self.pre] -= self._offset(v, np)
            return v
        return v.at[..., self.pre].add(-self._offset(v, jnp))

    def to_sampler(self, u):
        """NUTS's flat coordinates of the model's (NumPy, (..., d))."""
        u = np.array(u, dtype=np.float64)
        u[..., self.pre] += self._offset(u, np)
        return u

    def jacobian(self, v) -> np.ndarray:
        """d(model) / d(NUTS) at NUTS's point ``v`` (d,): the identity but the prefactor's row."""
        v = np.asarray(v, dtype=np.float64)
        J = np.eye(v.shape[0])
        for t, z in self.groups:
            n = z.stop - z.start
            J[self.pre, t] -= np.exp(v[t]) * np.mean(v[z])
            J[self.pre, z] -= np.exp(v[t]) / n
        return J

    def metric(self, mode_flat, cov) -> np.ndarray:
        """The Laplace covariance in NUTS's coordinates (linearised at the mode)."""
        Jinv = np.linalg.inv(self.jacobian(self.to_sampler(mode_flat)))
        return Jinv @ np.asarray(cov) @ Jinv.T

    def gradient(self, v, grad_model) -> np.ndarray:
        """NUTS's gradients (n, d) at points ``v`` (n, d) from the model's there."""
        out = np.array(grad_model, dtype=np.float64)
        for i, row in enumerate(np.atleast_2d(v)):
            out[i] = self.jacobian(row).T @ out[i]
        return out
