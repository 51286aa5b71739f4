"""``crater-infer fit``."""

from ..options import (
    campaign_laws,
    force_option,
    inputs,
    json_option,
    likelihood_option,
    model,
    observables_option,
    pool_option,
    progress,
    progress_option,
    sampling,
    sampling_options,
)
from ..output import save_and_show
from ..status import FAILED_CHECKS

HELP = "fit a crater law to a campaign"


def add_arguments(p) -> None:
    """The options of ``crater-infer fit``."""
    p.add_argument(
        "campaign",
        nargs="+",
        help="a campaign CSV file or folder; several are fitted together, each impact "
        "labelled with its campaign (--pool campaign gives each its own level)",
    )
    p.add_argument("--model", default="sh", help="crater-diameter law (default sh)")
    sampling_options(p)
    likelihood_option(p)
    pool_option(p)
    p.add_argument(
        "--eiv",
        action="store_true",
        help="errors in variables: true release heights and drop sizes latent where the "
        "campaign gives h_err or D_err",
    )
    observables_option(
        p, "fit these observables only, e.g. Dc (default: all the campaign measured)"
    )
    p.add_argument("--out", help="write the ArviZ DataTree to this NetCDF file")
    force_option(p, "replace an existing --out file")
    json_option(p)
    progress_option(p)


def run(args) -> int:
    from ...base.atomic import check_writable
    from ...inference import FitResult, fit

    if args.out:
        check_writable(args.out, args.force, inputs=inputs(args), kind="fit")
    for path in args.campaign:
        campaign_laws(path, "fit")
    result = fit(
        args.campaign if len(args.campaign) > 1 else args.campaign[0],
        model(args),
        sampling=sampling(args, progress=progress(args)),
    )
    status = save_and_show(result, args, FitResult.save)
    return status if result.diagnostics.ok else FAILED_CHECKS
