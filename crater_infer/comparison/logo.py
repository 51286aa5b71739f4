"""Leave-one-group-out elpd: refits without each liquid, bed or run (one compilation)."""

import math

import numpy as np

from ..errors import InputError
from ..inference import FitResult
from .loo import heldout


def group_labels(result: FitResult, group: str):
    """The group label of every observation of every block."""
    problem = result.built()[0]
    ds = problem.ds
    if group not in ds.coords and group not in ds:
        raise InputError(f"the campaign has no {group!r} labels to leave out by")
    labels = ds[group].values.astype(str)
    data = problem.data
    out = {}
    for b in result.spec.observables:
        if b != "Estar":
            out[b] = labels[np.asarray(data.block(b).idx)[: problem.counts[b]]]
        else:
            if group == "run":
                raise InputError("transitions carry no run label; leave out by liquid or grain")
            out[b] = ds[f"transition_{group}"].values.astype(str)
    return out


def logo(result: FitResult, group: str, seed=0):
    """Leave-one-group-out elpd by refitting without each group (one compilation)."""
    labels = group_labels(result, group)
    names = sorted(set(np.concatenate(list(labels.values()))))
    if len(names) < 2:
        raise InputError(
            f"leave-one-{group}-out needs at least two {group}s; the campaign has {len(names)}"
        )
    per_group = {}
    for i, name in enumerate(names):
        masks = {b: labels[b] != name for b in labels}
        held = heldout(result, masks, seed + 1000 + i)
        per_group[name] = float(sum(v.sum() for v in held.values()))
    values = np.array(list(per_group.values()))
    return {
        "elpd_logo": float(values.sum()),
        "logo_se": float(math.sqrt(values.size * np.var(values))),
        "per_group": per_group,
    }
