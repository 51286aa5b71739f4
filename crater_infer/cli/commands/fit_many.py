"""``crater-infer fit-many``."""

import json

from ...base.atomic import jsonable
from ..options import (
    campaign_laws,
    cluster_options,
    force_option,
    json_option,
    likelihood_option,
    model,
    observables_option,
    pool_option,
    progress,
    sampling,
    sampling_options,
)
from ..output import show
from ..status import FAILED_CHECKS

HELP = "fit one law to many campaigns (one compilation)"


def add_arguments(p) -> None:
    """The options of ``crater-infer fit-many``."""
    p.add_argument("campaigns", nargs="+", help="campaign CSV files or folders")
    p.add_argument("--model", required=True, help="crater-diameter law")
    likelihood_option(p)
    pool_option(p)
    observables_option(p, "fit these observables only, e.g. Dc (default: all each measured)")
    sampling_options(p)
    cluster_options(p, 0)
    p.add_argument("--out", help="folder for every fit (NAME.nc) and summary.json")
    force_option(p, "replace an existing --out folder")
    json_option(p, "print the summary as JSON")


def run(args) -> int:
    from ...workflows.batch import fit_many, summary_table

    for c in args.campaigns:
        campaign_laws(c, "fit-many")
    summary = fit_many(
        args.campaigns,
        model(args),
        out=args.out,
        force=args.force,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=progress(args),
        sampling=sampling(args),
    )
    show(json.dumps(jsonable(summary), indent=2) if args.json else summary_table(summary))
    return 0 if all(r["ok"] for r in summary["campaigns"]) else FAILED_CHECKS
