"""``crater-infer compare``."""

from ...base.options import COMPARED, GROUPS
from ...errors import InputError
from ..options import (
    campaign_laws,
    force_option,
    inputs,
    json_option,
    likelihood_option,
    load_fits,
    model,
    names,
    observables_option,
    pool_option,
    progress,
    progress_option,
    sampling,
    sampling_options,
)
from ..output import save_and_show

HELP = "compare crater laws on a campaign, or saved fits"


def add_arguments(p) -> None:
    """The options of ``crater-infer compare``."""
    p.add_argument("campaign", nargs="?", help="a campaign CSV file or folder")
    p.add_argument(
        "--fits",
        nargs="+",
        metavar="FIT.nc",
        help="compare these saved fits (crater-infer fit --out) instead of fitting",
    )
    p.add_argument("--models", default=",".join(COMPARED))
    p.add_argument("--criteria", default="loo,evidence", help="any of loo, logo, evidence")
    likelihood_option(p, "every model's (student: a few wild values pull the constants little)")
    pool_option(p)
    p.add_argument(
        "--group",
        choices=GROUPS,
        help="leave-one-group-out by this label (implies logo; default liquid)",
    )
    sampling_options(p)
    observables_option(
        p, "compare on these observables only, e.g. Dc (default: all the campaign measured)"
    )
    p.add_argument("--out", help="folder for comparison.json and every fit's NetCDF")
    force_option(p, "replace an existing --out folder")
    json_option(p)
    progress_option(p)


def run(args) -> int:
    from ...base.atomic import check_writable
    from ...comparison import compare, save_comparison

    if (args.campaign is None) == (not args.fits):
        raise InputError(
            "give a campaign (crater-infer compare CAMPAIGN --models ...) or saved fits "
            "(crater-infer compare --fits a.nc b.nc), not both"
        )
    if args.out:
        check_writable(args.out, args.force, directory=True, inputs=inputs(args))
    models, criteria = names(args.models), names(args.criteria)
    fits = None
    if args.fits:
        fits = load_fits(args.fits, "compare", args)
    else:
        campaign_laws(args.campaign, "compare")
    result = compare(
        args.campaign,
        [model(args, law) for law in models],
        fits=fits,
        criteria=criteria,
        group=args.group,
        sampling=sampling(args, progress=progress(args)),
    )
    return save_and_show(result, args, save_comparison)
