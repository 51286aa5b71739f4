"""The model's data as typed fields: what one compiled model needs of a campaign.

Every field is an array (or None where the campaign does not measure it), so the whole
:class:`ModelData` is a JAX pytree: one compiled model serves every campaign, or held-out
subset (through the ``mask`` fields), of the same shapes.
"""

from typing import Any, NamedTuple

import numpy as np

from .. import physics as ph
from ..campaign import BELOW_ESTAR
from ..errors import InputError


def bucket(n: int) -> int:
    """The padded length of n rows: at least 16, and at most 25% more than n.

    Campaigns of similar sizes then share array shapes, so one compiled model serves
    them all; the padded rows are masked out of the likelihood.
    """
    if n <= 16:
        return 16
    step = 2 ** (n.bit_length() - 3)
    return -(-n // step) * step


def _pad(a, n, fill=None):
    """``a`` lengthened to ``n`` along its first axis (with its first value, or ``fill``)."""
    a = np.asarray(a)
    if a.shape[0] >= n:
        return a
    value = a[:1] if fill is None else np.full((1, *a.shape[1:]), fill, dtype=a.dtype)
    if value.shape[0] == 0:
        value = np.zeros((1, *a.shape[1:]), dtype=a.dtype)
    return np.concatenate([a, np.repeat(value, n - a.shape[0], axis=0)])


class Measured(NamedTuple):
    """A positive observable measured at some impacts."""

    idx: object  # the impacts (indices into ``ModelData.impacts``)
    err_rel: object  # the row's relative measurement error (0 where none is stated)
    mask: object  # False where an observation is held out


class Labels(NamedTuple):
    """Morphology labels: below (ring, pellet) or above (asymmetric, splash) E*."""

    idx: object  # the labelled impacts
    cfg: object  # each one's configuration (index into ``ModelData.configs``)
    mask: object


class Transitions(NamedTuple):
    """Measured transition energies, one per configuration row of transitions.csv."""

    cfg: object
    err_rel: object
    mask: object


class Group(NamedTuple):
    """Which group (liquid, grain, or a label: session, campaign, ...) each impact and
    each configuration has."""

    idx: object  # per impact
    ids: object  # 0 .. n_groups - 1 (its length is the number of groups)
    cfg_idx: object  # per configuration (None without configurations, or for a label
    # that varies within one liquid, grain and drop size: E* takes its population mean)


class LatentHeights(NamedTuple):
    """Errors in variables: the impacts whose release heights (``idx``, ``h``, ``rel``: the
    relative error) or drop sizes (``D_idx``, ``D_rel``) are uncertain; ``rows``, every
    impact with either, where the energy follows the true values: from the true height and
    size where E came from h (``from_h``, with ``h_at`` the height there), as the true
    size's mass where it came from U (``from_U``), unchanged where it was given."""

    idx: Any
    h: Any
    rel: Any
    D_idx: Any
    D_rel: Any
    rows: Any
    h_pos: Any  # where each of ``idx`` sits in ``rows``
    from_h: Any
    from_U: Any
    h_at: Any


class ModelData(NamedTuple):
    """A campaign as the model sees it."""

    impacts: ph.Impact
    groups: dict  # name -> Group: liquid, grain and each pooled label
    Dc: Measured | None = None
    dc: Measured | None = None
    Dg: Measured | None = None
    morphology: Labels | None = None
    Estar: Transitions | None = None
    configs: ph.Impact | None = None  # (liquid, grain, D) configurations where E* is solved
    eiv: LatentHeights | None = None
    more: dict | None = None  # the user's observables: name -> Measured

    def block(self, name: str):
        """The observation block ``name`` (a shipped one's field, or one of ``more``)."""
        if name in self._fields:
            return getattr(self, name)
        return (self.more or {})[name]

    def with_masks(self, masks: dict) -> "ModelData":
        """The same data with the observations where ``masks[block]`` is False held out.

        A mask covers the block's real observations; its padding stays masked.
        """
        out = self
        for block, keep in masks.items():
            part = self.block(block)
            keep = _pad(np.asarray(keep, dtype=bool), part.mask.shape[0], False)
            part = part._replace(mask=np.asarray(keep))
            if block in self._fields:
                out = out._replace(**{block: part})
            else:
                out = out._replace(more={**(out.more or {}), block: part})
        return out


def _rel(err, value):
    """Relative measurement error, 0 where the row states none."""
    out = np.where(np.isfinite(err), err / value, 0.0)
    return np.where(np.isfinite(out), out, 0.0)


def _f64(a):
    return np.asarray(a, dtype=np.float64)


def _measured(ds, name, pad):
    """(Measured, observations) of the positive observable ``name``."""
    value = ds[name].values
    use = np.isfinite(value)
    if ph.OBSERVABLES[name].below_estar and "morphology" in ds:
        # the liquid-marble model describes residues below E* only
        use &= np.isin(ds.morphology.values, ("",) + BELOW_ESTAR)
    idx = np.flatnonzero(use)
    err = ds[f"{name}_err"].values[idx] if f"{name}_err" in ds else np.full(idx.size, np.nan)
    n = pad(idx.size)
    part = Measured(
        np.asarray(_pad(idx, n, 0)),
        np.asarray(_pad(_rel(err, value[idx]), n, 0.0)),
        np.asarray(_pad(np.ones(idx.size, bool), n, False)),
    )
    return part, np.asarray(_pad(value[idx], n))


class _Configurations:
    """Numbers each (liquid, grain, D) configuration once, in order of first use."""

    def __init__(self, ds):
        self.ds, self.keys = ds, {}

    @staticmethod
    def key(liquid, grain, D):
        return (liquid, grain, round(float(D) * 1e9))

    def of(self, liquid, grain, D) -> int:
        return self.keys.setdefault(self.key(liquid, grain, D), len(self.keys))

    def rows(self) -> np.ndarray:
        """The first impact of each configuration."""
        ds, first = self.ds, dict[tuple, int]()
        for i in range(ds.sizes["impact"]):
            first.setdefault(self.key(ds.liquid.values[i], ds.grain.values[i], ds.D.values[i]), i)
        return np.asarray([first[k] for k in self.keys])

    def members(self) -> list[np.ndarray]:
        """The impacts of each configuration."""
        of: dict = {}
        for i, k in enumerate(zip(self.ds.liquid.values, self.ds.grain.values, self.ds.D.values)):
            of.setdefault(self.key(*k), []).append(i)
        return [np.asarray(of.get(k, []), dtype=int) for k in self.keys]


def _labels(ds, configs, pad):
    label = ds.morphology.values.astype(str)
    idx = np.flatnonzero(label != "")
    cfg = [configs.of(ds.liquid.values[i], ds.grain.values[i], ds.D.values[i]) for i in idx]
    n = pad(idx.size)
    part = Labels(
        np.asarray(_pad(idx, n, 0)),
        np.asarray(_pad(np.asarray(cfg, dtype=int), n, 0)),
        np.asarray(_pad(np.ones(idx.size, dtype=bool), n, False)),
    )
    above = ~np.isin(label[idx], BELOW_ESTAR)
    return part, np.asarray(_pad(above.astype(np.int32), n, 0), dtype=np.int32)


def _transitions(ds, configs, pad):
    cfg = []
    for tl, tg, tD in zip(
        ds.transition_liquid.values, ds.transition_grain.values, ds.transition_D.values
    ):
        same = np.flatnonzero((ds.liquid.values == tl) & (ds.grain.values == tg))
        nearest = same[np.argmin(np.abs(ds.D.values[same] - tD))]
        cfg.append(configs.of(tl, tg, ds.D.values[nearest]))
    err = ds.Estar_err.values if "Estar_err" in ds else np.full(len(cfg), np.nan)
    n = pad(len(cfg))
    part = Transitions(
        np.asarray(_pad(np.asarray(cfg, dtype=int), n, 0)),
        np.asarray(_pad(_rel(err, ds.Estar.values), n, 0.0)),
        np.asarray(_pad(np.ones(len(cfg), dtype=bool), n, False)),
    )
    return part, np.asarray(_pad(ds.Estar.values, n))


def _latent_heights(ds):
    if "h_err" not in ds and "D_err" not in ds:
        raise InputError(
            "errors in variables needs release-height or drop-size errors: add an h_err "
            "column (with h) or a D_err column (each drop's size error) to the campaign"
        )
    n = ds.sizes["impact"]
    h_err = ds.h_err.values if "h_err" in ds else np.full(n, np.nan)
    D_err = ds.D_err.values if "D_err" in ds else np.full(n, np.nan)
    source = ds.energy_from.values
    idx = np.flatnonzero(np.isfinite(h_err) & (source == "h"))
    D_idx = np.flatnonzero(np.isfinite(D_err) & (D_err > 0))
    rows = np.union1d(idx, D_idx).astype(int)
    h = ds.h.values
    return LatentHeights(
        np.asarray(idx),
        np.asarray(h[idx]),
        np.asarray(h_err[idx] / h[idx]),
        np.asarray(D_idx),
        np.asarray(D_err[D_idx] / ds.D.values[D_idx]),
        np.asarray(rows),
        np.asarray(np.searchsorted(rows, idx)),
        np.asarray(source[rows] == "h"),
        np.asarray(source[rows] == "U"),
        np.asarray(np.where(source[rows] == "h", h[rows], 1.0)),
    )


def build_data(ds, observables, eiv=False, pad=True, widths=None, pool=()):
    """(data, obs, labels, counts): the model's :class:`ModelData`, observations (padded),
    material names, and the real number of rows of each block (and of ``impact``).

    With ``pad``, every block is lengthened to a :func:`bucket` size, its padding masked,
    so campaigns of similar sizes share one compiled model (not with ``eiv``, whose latent
    heights are parameters). ``widths`` (block, ``impact`` or ``configs`` -> rows) pads
    those to at least that many rows: a batch of campaigns whose counts differ (simulations
    of one design, a lab's sessions) then shares one set of shapes. ``pool``: the labels
    (beyond liquid and grain) whose groups the model needs.
    """
    base = bucket if pad and not eiv else (lambda n: n)

    def sized(name):
        return lambda n: max(base(n), int((widths or {}).get(name, 0)))

    n_impacts = ds.sizes["impact"]
    size = sized("impact")
    impacts = ph.Impact(*(_f64(_pad(ds[k].values, size(n_impacts))) for k in ph.impact.FIELDS))
    fields: dict[str, Any] = {}
    obs: dict = {}
    more: dict = {}
    for name in ph.sizes():
        if name in observables:
            part, obs[name] = _measured(ds, name, sized(name))
            (fields if name in ph.SIZES else more)[name] = part
    if more:
        fields["more"] = more

    names = list(dict.fromkeys(("liquid", "grain", *pool)))
    found = {k: np.unique(ds[k].values.astype(str), return_inverse=True) for k in names}
    labels = {k: tuple(found[k][0]) for k in names}
    cfg_idx = dict.fromkeys(names)
    if "morphology" in observables or "Estar" in observables:
        # E* is solved once per configuration (liquid, grain, D), not per impact
        configs = _Configurations(ds)
        if "morphology" in observables:
            fields["morphology"], obs["morphology"] = _labels(ds, configs, sized("morphology"))
        if "Estar" in observables:
            fields["Estar"], obs["Estar"] = _transitions(ds, configs, sized("Estar"))
        rows = _pad(configs.rows(), sized("configs")(len(configs.keys)))  # padding: config 0
        fields["configs"] = ph.Impact(
            None, *(_f64(ds[k].values[rows]) for k in ph.impact.FIELDS[1:])
        )
        members = configs.members() if len(names) > 2 else []  # only a label needs them
        for k in names:  # a configuration's group, where all its impacts share one
            idx = found[k][1]
            # a configuration is one liquid on one bed: those two always hold
            if k in ("liquid", "grain") or all(len(set(idx[r])) == 1 for r in members):
                cfg_idx[k] = np.asarray(idx[rows])
    n = size(n_impacts)
    groups = {
        k: Group(np.asarray(_pad(found[k][1], n, 0)), np.arange(len(labels[k])), cfg_idx[k])
        for k in names
    }
    if eiv:
        fields["eiv"] = _latent_heights(ds)
    counts = {"impact": n_impacts}
    if "configs" in fields:
        counts["configs"] = len(configs.keys)
    counts |= {b: int(np.asarray(fields[b].mask).sum()) for b in ph.OBSERVABLES if b in fields}
    counts |= {b: int(np.asarray(part.mask).sum()) for b, part in more.items()}
    return ModelData(impacts, groups, **fields), obs, labels, counts
