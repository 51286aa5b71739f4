"""A model's potential and constraining maps, compiled once for all data of its shapes."""

import functools
import json
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .. import physics as ph
from ..models import distribution, prior_centre
from .program_store import Program, signature

ROWS = 1000  # draws per call of the batched functions: one compiled size for any budget
CHUNK_VALUES = 2**22  # pointwise values computed per compiled call (bounds the work memory)
GRADIENT_ROWS = 64  # points per call of the gradient program, at most


def over_rows(fn, n, chunk, args_of, trim=None) -> dict:
    """``fn(*args_of(rows))`` (returning a flat dict) over rows 0..n-1, ``chunk`` at a time.

    ``rows`` is a slice, or for the last chunk the indices of its rows padded by repeating
    its final row, so one compiled size serves any ``n``; each output goes into one
    preallocated array, its rows in order, after ``trim(name, value)`` where given (to drop
    a block's padding). A chunk is handed to ``fn`` before the previous one's outputs are
    read, so that JAX computes one while this prepares the next.
    """
    out: dict = {}

    def keep(start, count, result):
        for name, v in result.items():
            v = np.asarray(v)[:count]
            if trim is not None:
                v = trim(name, v)
            if name not in out:
                out[name] = np.empty((n, *v.shape[1:]), v.dtype)
            out[name][start : start + count] = v

    pending = None
    for start in range(0, n, chunk):
        count = min(chunk, n - start)
        rows = (
            slice(start, start + chunk)
            if count == chunk
            else np.minimum(np.arange(start, start + chunk), n - 1)
        )
        result = fn(*args_of(rows))
        if pending is not None:
            keep(*pending)
        pending = (start, count, result)
    if pending is not None:
        keep(*pending)
    return out


def forward_rows(width, d) -> int:
    """Draws per call of the forward program for ``width`` observations (padding included)
    and ``d`` unconstrained parameters: a mode's 1 + 2 d + 2 d^2 points (rounded up to 64),
    so each Newton step computes no padding, or ``ROWS`` where they are more; at most
    ``CHUNK_VALUES`` pointwise values."""
    points = 1 + 2 * d + 2 * d * d
    rows = -(-points // 64) * 64 if points <= ROWS else ROWS
    return min(rows, max(1, CHUNK_VALUES // max(width, 1)))


@dataclass(eq=False)
class Transforms:
    """A model's potential and constraining maps, jitted, with the functions built on them.

    Each takes ``(u, data, obs)``: unconstrained values, then the model's data. One
    Transforms serves every campaign of the same model structure (law, observables,
    options, priors) and shapes, so nothing is traced or compiled twice; it holds no
    data, only the model and its compiled functions.
    """

    model: Callable
    potential_fn: Callable
    postprocess_fn: Callable
    z: dict  # initial unconstrained values (from the priors alone)
    unravel: Callable
    store_key: str | None = None  # names the structure across processes (None: this one only)
    compiled: dict = field(default_factory=dict)  # samplers and predictive draws by budget
    spec: Any = None  # the model's ModelSpec and priors, for the forward program
    priors: dict = field(default_factory=dict)

    def program(self, name, fn, example, before_export=None) -> Program:
        """``fn`` compiled ahead for arguments shaped like ``example`` (made once);
        ``before_export`` runs first where ``fn`` must be traced (not loaded)."""
        key = ("program", name, signature(example))
        if key not in self.compiled:
            store = None if self.store_key is None else f"{self.store_key}|{name}"
            self.compiled[key] = Program(fn, example, store, name=name, before_export=before_export)
        return self.compiled[key]

    def programs(self) -> list[Program]:
        """Every program made for this structure, in the order made."""
        return [p for p in self.compiled.values() if isinstance(p, Program)]

    @functools.cached_property
    def unravel_size(self) -> int:
        """The length of the flat unconstrained vector."""
        return int(ravel_pytree(self.z)[0].shape[0])

    @functools.cached_property
    def gradient_rows(self) -> int:
        """Points per call of the gradient program: a central-difference Hessian's
        2 d + 1 (at most ``GRADIENT_ROWS``, more taking several calls)."""
        return min(2 * self.unravel_size + 1, GRADIENT_ROWS)

    def gradient_program(self, data, obs) -> Program:
        """The potential's value and gradient at ``gradient_rows`` flat vectors,
        ``(points, data, obs)`` -> (values, gradients): the one program holding the
        gradient outside NUTS (the mode, its Hessian, NUTS's starting points)."""
        rows = jax.ShapeDtypeStruct((self.gradient_rows, self.unravel_size), jnp.float64)
        return self.program("gradient", self._batched_value_and_grad, (rows, data, obs))

    def _batched_value_and_grad(self, points, data, obs):
        one = jax.value_and_grad(self.flat_potential)
        return jax.vmap(one, in_axes=(0, None, None))(points, data, obs)

    def value_and_grad(self, points, data, obs):
        """The potential's values (n,) and gradients (n, d) at flat vectors (n, d), as
        NumPy arrays, ``gradient_rows`` a call (the last call padded)."""
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        program = self.gradient_program(data, obs)
        out = over_rows(
            lambda X: dict(enumerate(program(X, data, obs))),
            points.shape[0],
            self.gradient_rows,
            lambda idx: (points[idx],),
        )
        return out[0], out[1]

    def constrain(self, flat_draws, data, obs):
        """Constrained samples (dict of arrays, leading sample dims kept) from flat draws,
        in NumPy, with the deterministic sites (errors in variables' true energies and
        sizes) from the forward program where the model has any."""
        from .pointwise import constrain

        flat_draws = np.asarray(flat_draws, dtype=np.float64)
        lead = flat_draws.shape[:-1]
        values = constrain(flat_draws.reshape(-1, flat_draws.shape[-1]), self.priors, self.z)
        if self.spec.eiv:
            f = self.forecast(values, data)
            values |= {k: v for (kind, k), v in f.items() if kind == "det"}
        return {k: v.reshape(lead + v.shape[1:]) for k, v in values.items()}

    @functools.cached_property
    def flat_potential(self):
        """The potential of a flat unconstrained vector, ``(v, data, obs)``."""

        def potential(v, data, obs):
            return self.potential_fn(self.unravel(v), data, obs)

        return potential

    def forward_program(self, data, rows) -> Program:
        """The model's forecast at ``rows`` draws a call: each block's location and scale
        (or logits), the jamming check and the deterministic sites, from the sampled
        sites' constrained values (the one program predictive draws, the pointwise log
        likelihood, refits and the figures share)."""
        example = {
            k: jax.ShapeDtypeStruct((rows, *np.shape(v)), jnp.float64) for k, v in self.z.items()
        }
        return self.program(f"forward-{rows}", self._forward_rows, (example, data))

    def _forward_rows(self, samples, data):
        from ..models.forward import forward

        names = self.spec.parameter_names()
        fixed = {n: jnp.asarray(self.priors[n]["value"]) for n in names if n not in samples}

        def one(s):
            p = {n: s[n] if n in s else fixed[n] for n in names}
            f = forward(p, s, data, self.spec)
            out = {("loc", b): v for b, v in f.loc.items()}
            out |= {("scale", b): jnp.broadcast_to(v, f.loc[b].shape) for b, v in f.scale.items()}
            out |= {("det", k): v for k, v in f.deterministic.items()}
            if f.logits is not None:
                out["logits", "morphology"] = f.logits
            out["jam", "ok"] = f.jam_ok
            return out

        return jax.vmap(one)(samples)

    def rows(self, data) -> int:
        """Draws per call of the forward program for data of these shapes
        (:func:`forward_rows`)."""
        width = sum(np.shape(data.block(b).mask)[0] for b in self.spec.observables)
        return forward_rows(width, self.unravel_size)

    def forecast(self, samples, data, rows=None) -> dict:
        """:meth:`forward_program` over every draw of ``samples`` (constrained values of the
        sampled sites, flat over draws), ``rows`` a call (the last call padded)."""
        samples = {k: np.asarray(samples[k]) for k in self.z}
        n = next(iter(samples.values())).shape[0]
        rows = self.rows(data) if rows is None else rows
        program = self.forward_program(data, rows)
        return over_rows(
            program, n, rows, lambda idx: ({k: v[idx] for k, v in samples.items()}, data)
        )

    def log_posterior(self, flat, data, obs, rows=None) -> np.ndarray:
        """The log unnormalised posterior density of flat unconstrained vectors (n, d),
        Jacobians included (minus NumPyro's potential energy): from the constraining and
        forward programs and NumPy, with no program of its own. Far from the posterior (a
        mode finder's trial step, a proposal's tail) the density may be -inf or NaN, said
        by its value, not by a warning."""
        with np.errstate(all="ignore"):
            return self._log_posterior(flat, data, obs, rows)

    def _log_posterior(self, flat, data, obs, rows):
        from .pointwise import LOG_2PI, constrain, log_jacobian, log_prior_density

        flat = np.atleast_2d(np.asarray(flat, dtype=float))
        n = flat.shape[0]
        sampled = constrain(flat, self.priors, self.z)
        f = self.forecast(sampled, data, rows)
        total = log_jacobian(flat, self.priors, self.z)
        for k, v in sampled.items():
            v = v.reshape(n, -1)
            if k in self.priors:
                total = total + log_prior_density(self.priors[k], v).sum(axis=1)
            else:  # a standard normal latent site (pooled offsets, errors in variables)
                total = total + (-0.5 * v * v - 0.5 * LOG_2PI).sum(axis=1)
        for b in self.spec.observables:
            ll = observable_log_likelihood(b, f, obs[b], self.spec)
            mask = np.asarray(data.block(b).mask, dtype=bool)
            total = total + np.where(mask, ll, 0.0).sum(axis=1)
        return np.where(np.asarray(f["jam", "ok"], dtype=bool), total, -np.inf)

    def log_likelihood(self, samples, data, obs):
        """Pointwise log likelihood of every observation at constrained samples (flat)."""

        f = self.forecast(samples, data)
        return {
            b: observable_log_likelihood(b, f, obs[b], self.spec) for b in self.spec.observables
        }


def observable_log_likelihood(block, forecast: dict, y, spec):
    """A block's pointwise log likelihood (draws, observations) from a forecast."""
    from .pointwise import log_likelihood

    if block == "morphology":
        return log_likelihood(block, y, logits=forecast["logits", block])
    return log_likelihood(block, y, forecast["loc", block], forecast["scale", block], spec=spec)


_CACHE: "OrderedDict[tuple, Transforms]" = OrderedDict()
CACHE_SIZE = 16  # model structures kept compiled in one process


def structure_key(problem) -> tuple:
    """What decides the compiled code: the model (spec and priors) and the data's shapes."""
    leaves, tree = jax.tree_util.tree_flatten((problem.data, problem.obs))
    shapes = tuple((jnp.shape(a), jnp.result_type(a).name) for a in leaves)
    return problem.spec, json.dumps(problem.priors, sort_keys=True), str(tree), shapes


def model_transforms(problem) -> Transforms:
    """The compiled potential and transforms of a problem's model structure.

    Made once per structure (law, observables, options, priors, data shapes) and kept
    for the process (the last ``CACHE_SIZE``), so a second campaign of the same
    structure reuses every compiled function: no tracing, no compilation.
    """
    from ..base.config import default_compilation_cache

    default_compilation_cache()  # compiled programs kept on disk, as on the command line
    key = structure_key(problem)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    compiled_model = _build_transforms(problem)
    _CACHE[key] = compiled_model
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return compiled_model


def unconstrained(prior, value):
    """``value`` of a site in unconstrained space: a parameter's by the bijection onto its
    prior's support; a standard-normal latent's (``prior`` None) is its own."""
    from numpyro.distributions.transforms import biject_to

    value = jnp.asarray(value)
    return value if prior is None else biject_to(distribution(prior).support).inv(value)


def _build_transforms(problem) -> Transforms:
    from numpyro.infer.util import constrain_fn, potential_energy

    model = problem.model
    init = {
        n: np.asarray(prior_centre(problem.priors[n]), dtype=np.float64)
        for n in problem.spec.parameter_names()
        if problem.priors[n]["dist"] != "fixed"
    }
    for group in problem.spec.pool:
        init[f"z_{group}"] = np.zeros(problem.data.groups[group].ids.shape[0])
    for key, label, _ in problem.spec.scale_pools():
        init[f"z_scale_{key}"] = np.zeros(problem.data.groups[label].ids.shape[0])
    if problem.spec.eiv and problem.data.eiv.idx.shape[0]:
        init["h_z"] = np.zeros(problem.data.eiv.idx.shape[0])
    if problem.spec.eiv and problem.data.eiv.D_idx.shape[0]:
        init["D_z"] = np.zeros(problem.data.eiv.D_idx.shape[0])
    # each site's unconstrained start, by the bijection NumPyro's unconstrain_fn would use
    # (that of its support), without tracing the model and its likelihood to find them
    # (compiled, as unconstrain_fn was: the same bits as XLA rounds them, 20 ms)
    priors = {n: problem.priors.get(n) for n in init}
    z = jax.jit(lambda v: {n: unconstrained(priors[n], x) for n, x in v.items()})(init)
    potential = jax.jit(lambda u, d, o: potential_energy(model, (d,), {"obs": o}, u))
    post = jax.jit(
        lambda u, d, o: constrain_fn(model, (d,), {"obs": o}, u, return_deterministic=True)
    )
    shipped = ph.get_law(problem.spec.law).origin == ph.laws.SHIPPED
    store_key = "|".join(map(str, structure_key(problem))) if shipped else None
    return Transforms(
        model,
        potential,
        post,
        z,
        ravel_pytree(z)[1],
        store_key,
        spec=problem.spec,
        priors=problem.priors,
    )
