"""What the model says of a campaign at given parameters: the one function that the NumPyro
model (the declaration), the flat potential and the forward program over draws share.

:func:`forward` returns, per observation block, the likelihood's location and scale (a
positive size or a measured E*, on the log scale) or its logits (morphology labels),
whether the jamming criterion has a root at every configuration, and the deterministic
quantities of errors in variables (the true energies and drop sizes).
"""

from typing import Any, NamedTuple

import jax.numpy as jnp
from jax.scipy.special import log_ndtr

from .. import physics as ph


class Forecast(NamedTuple):
    """The model's view of a campaign at one set of parameters."""

    loc: dict  # block -> location of log y (sizes, Estar)
    scale: dict  # block -> scale of log y
    logits: Any  # morphology: log odds of "below E*" per label (None without labels)
    jam_ok: Any  # True where every configuration's E* was found (a scalar)
    deterministic: dict  # "E_true", "D_true" with errors in variables
    probit: Any = None  # morphology: z, the label's probability Phi(z) (its logits' root)


def true_inputs(lat, x, D_z=None, h_z=None):
    """Errors in variables: the impacts ``x`` at their latent true release heights and drop
    sizes (each log-normal about the measured value with its error: ``D_z``, ``h_z`` are
    the standard normal offsets), the energy following them. Returns (impacts, the
    deterministic ``E_true`` and ``D_true``)."""
    D, h_at, det = jnp.asarray(x.D), jnp.asarray(lat.h_at), {}
    if lat.D_idx.shape[0]:
        D_true = x.D[lat.D_idx] * jnp.exp(lat.D_rel * D_z)
        D = D.at[lat.D_idx].set(D_true)
        det["D_true"] = D_true
    if lat.idx.shape[0]:
        h_at = h_at.at[lat.h_pos].set(lat.h * jnp.exp(lat.rel * h_z))
    rows = lat.rows
    D_r, rho_r, E_r = D[rows], x.rho[rows], x.E[rows]
    E_true = jnp.where(
        lat.from_h,
        ph.energy_from_height(h_at, D_r, rho_r),
        jnp.where(lat.from_U, E_r * (D_r / x.D[rows]) ** 3, E_r),  # U kept, the mass true
    )
    det["E_true"] = E_true
    return x._replace(D=D, E=jnp.asarray(x.E).at[rows].set(E_true)), det


def forward(p: dict, latent: dict, data, spec) -> Forecast:
    """The likelihood's parameters of every block at the global parameters ``p`` and the
    latent ones (``z_liquid``, ``z_grain`` of partial pooling; ``D_z``, ``h_z`` of errors
    in variables)."""
    law = ph.get_law(spec.law)
    x, det = data.impacts, {}
    if spec.eiv and data.eiv.rows.shape[0]:
        x, det = true_inputs(data.eiv, x, latent.get("D_z"), latent.get("h_z"))

    p_imp, p_cfg = dict(p), dict(p)
    if spec.pool:
        pre = law.prefactor
        log_imp = jnp.zeros(data.groups["liquid"].idx.shape[0])
        log_cfg = jnp.zeros(data.configs.D.shape[0]) if data.configs is not None else None
        for name in spec.pool:
            group = data.groups[name]
            offset = p[f"tau_{name}"] * latent[f"z_{name}"]
            log_imp = log_imp + offset[group.idx]
            if log_cfg is not None and group.cfg_idx is not None:
                log_cfg = log_cfg + offset[group.cfg_idx]
        p_imp[pre] = p[pre] * jnp.exp(log_imp)
        if log_cfg is not None:
            p_cfg[pre] = p[pre] * jnp.exp(log_cfg)

    loc, scale, logits, probit, jam_ok = {}, {}, None, None, jnp.asarray(True)
    shape_blocks = [b for b in ph.sizes() if b in spec.observables]
    if shape_blocks:
        index = {b: data.block(b).idx for b in shape_blocks}
        log_mu = ph.log_observables(law, p_imp, x, need=shape_blocks, width=spec.width, index=index)
        for b in shape_blocks:
            loc[b] = log_mu[b]
            scale[b] = jnp.sqrt(p[f"sigma_{b}"] ** 2 + data.block(b).err_rel ** 2)
        for key, label, names in spec.scale_pools():  # a group's measurement scale
            offset = p[f"tau_scale_{key}"] * latent[f"z_scale_{key}"]
            for b in names:
                loc[b] = loc[b] + offset[data.groups[label].idx[index[b]]]

    if data.configs is not None:
        log_estar, ok = ph.log_transition_energy(law, p_cfg, data.configs)
        jam_ok = jnp.all(ok)
        log_estar = jnp.where(ok, log_estar, 0.0)
        if "morphology" in spec.observables:
            m = data.morphology
            probit = (jnp.log(x.E[m.idx]) - log_estar[m.cfg]) / p["sigma_Estar"]
            logits = log_ndtr(probit) - log_ndtr(-probit)  # (read after sampling; the likelihood
            # itself takes z: one log_ndtr a label, see models.crater.Probit)
        if "Estar" in spec.observables:
            t = data.Estar
            loc["Estar"] = log_estar[t.cfg]
            scale["Estar"] = jnp.sqrt(p["sigma_Estar"] ** 2 + t.err_rel**2)
    return Forecast(loc, scale, logits, jam_ok, det, probit)
