"""A campaign turned into a model: the problem every inference method works on."""

import functools
import json
from collections.abc import Callable
from dataclasses import dataclass

import jax
import numpy as np
import xarray as xr

from .. import physics as ph
from ..base.options import Model, model_of, option
from ..campaign.load import is_parameter, known_parameters, load_campaigns
from ..errors import InputError
from ..models import ModelData, ModelSpec, build_data, crater_model, observables_of, resolve_priors
from ..models.crater import split_pool
from ..models.laws import check_law


@dataclass
class Problem:
    """A campaign turned into a model: what every method needs."""

    ds: xr.Dataset
    spec: ModelSpec
    priors: dict
    data: ModelData
    obs: dict
    labels: dict
    model: Callable
    counts: dict  # the real rows of each block and of "impact" (the arrays are padded)

    @property
    def real_obs(self) -> dict:
        """The observations without their padding."""
        return {b: np.asarray(v)[: self.counts[b]] for b, v in self.obs.items()}


def _law_of(ds, model):
    """The law called ``model``, or a pointer to the campaign's laws file that defines it."""
    if model not in ph.LAWS and ds.attrs.get("laws_file"):
        raise InputError(
            f"unknown law {model!r}; the campaign names its own laws in "
            f"{ds.attrs['laws_file']}: load them first with crater_infer.load_laws(...)"
        )
    return ph.get_law(model)


def check_prior_names(priors: dict, where: str) -> None:
    """Refuse a campaign's prior that names no parameter of any registered law."""
    known = known_parameters()
    unknown = sorted(n for n in priors if not is_parameter(n))
    if unknown:
        raise InputError(
            f"{where}: campaign.toml [priors] {unknown[0]!r} is not a parameter of any "
            f"law; parameters: {', '.join(sorted(known))}"
        )


def _check_wanted(wanted, found) -> None:
    """Refuse observables to fit that are no observable's name, or that the campaign does
    not measure, naming those it does."""
    unknown = [b for b in wanted if b not in ph.OBSERVABLES]
    given = option("observables", ",".join(wanted))
    if unknown:
        raise InputError(
            f"{given}: {unknown[0]!r} is not an observable; the observables are "
            f"{', '.join(ph.OBSERVABLES)}"
        )
    missing = [b for b in wanted if b not in found]
    if missing:
        raise InputError(
            f"{given}: the campaign does not measure {', '.join(missing)}; it measures "
            f"{', '.join(found) or 'none of them'}"
        )


def build_problem(campaign, model: "Model | str" = "sh", *, widths=None, **options) -> Problem:
    """Assemble the model of a campaign (a path or a loaded Dataset): ``model`` a
    :class:`~crater_infer.base.options.Model` record or a law's name, ``options`` the
    record's fields as shortcuts (as :func:`crater_infer.fit` takes them); ``widths`` as
    in :func:`crater_infer.models.data.build_data`."""
    record = model_of(model, **options)
    model, priors, likelihood = record.law, record.priors, record.likelihood
    pool, eiv, wanted = record.pool, record.eiv, record.observables
    ds = load_campaigns(campaign)  # a Dataset, a path, or several paths
    law = _law_of(ds, model)
    found = observables_of(ds)
    if wanted is not None:
        _check_wanted(wanted, found)
        found = tuple(b for b in found if b in wanted)
    from ..models.observables import check_shadowing

    for b in found:  # a law registered after an observable may shadow its parameters
        o = ph.OBSERVABLES.get(b)
        if o is not None and o.origin != ph.laws.SHIPPED:
            check_shadowing(b, [p for p in o.params if p != o.scatter], [law])
    labels_pooled, scales = split_pool(pool)
    spec = ModelSpec(
        law=model,
        observables=found,
        likelihood=likelihood,
        pool=labels_pooled,
        eiv=eiv,
        scales=scales,
    )
    taken = [*spec.parameter_names(), *ph.OBSERVABLES]  # what a pooled label cannot be named
    for label in spec.labels():
        if label not in ds.coords or ds[label].dims != ("impact",):
            have = [k for k, v in ds.coords.items() if v.dims == ("impact",)]
            raise InputError(
                f"{option('pool', label)}: the campaign has no column {label!r} to pool over; "
                f"its labels: {', '.join(have)}"
            )
        if label in taken:
            raise InputError(
                f"{option('pool', label)}: the column {label!r} is named as the model's "
                f"{'parameter' if label in spec.parameter_names() else 'observable'} "
                f"{label!r}; rename the column (e.g. {label}_label) to pool by it"
            )
        values = ds[label].values.astype(str)
        empty = np.flatnonzero(values == "")
        if empty.size:
            rows = ds["file_row"].values[empty] if "file_row" in ds else empty + 2
            shown = ", ".join(str(int(r)) for r in rows[:5]) + (" ..." if empty.size > 5 else "")
            raise InputError(
                f"{option('pool', label)}: {empty.size} row(s) have no {label} (row(s) {shown} "
                f"of the impacts); give every row its {label}, or name their group (e.g. "
                "unknown) to pool them as one"
            )
        groups = sorted(set(values))
        if len(groups) < 2:
            raise InputError(
                f"{option('pool', label)}: the campaign has one {label} ({groups[0]}); partial "
                f"pooling needs at least two {label}s to pool over: leave out the pooling"
            )
    if law.origin != ph.laws.SHIPPED:
        # a user's law is checked on this campaign's impacts before any sampling
        check_law(law, ph.Impact(*(ds[k].values for k in ph.impact.FIELDS)), "on the campaign")
    data, obs, labels, counts = build_data(ds, found, eiv=eiv, widths=widths, pool=spec.labels())
    data = jax.device_put(data)  # once: every program call takes the arrays as they are
    campaign_priors = json.loads(ds.attrs.get("priors", "{}") or "{}")
    check_prior_names(campaign_priors, ds.attrs.get("source", "the campaign"))
    campaign_priors = {k: v for k, v in campaign_priors.items() if k in spec.parameter_names()}
    pri = resolve_priors(law, spec.parameter_names(), campaign_priors, priors)
    model_fn = functools.partial(crater_model, spec=spec, priors=pri)
    return Problem(ds, spec, pri, data, obs, labels, model_fn, counts)
