"""``crater-infer report``."""

import sys

from ...base.options import REPORTED
from ...errors import InputError
from ..options import (
    campaign_laws,
    force_option,
    likelihood_option,
    load_fits,
    model,
    names,
    observables_option,
    pool_option,
    sampling,
    sampling_options,
)

HELP = "write a model-selection report (one HTML file)"


def add_arguments(p) -> None:
    """The options of ``crater-infer report``."""
    p.add_argument("campaign", nargs="?", help="a campaign CSV file or folder")
    p.add_argument("--models", default=",".join(REPORTED))
    p.add_argument("--fits", nargs="+", metavar="FIT.nc", help="report on these saved fits")
    p.add_argument("--demo", action="store_true", help="run on the bundled zhao2015-design")
    likelihood_option(p, "every model's (student: a few wild values pull the constants little)")
    pool_option(p)
    observables_option(
        p, "report on these observables only, e.g. Dc (default: all the campaign measured)"
    )
    sampling_options(p)
    p.add_argument("--out", default="report.html", help="the HTML file (default report.html)")
    p.add_argument(
        "--figures", metavar="DIR", help="also write every figure into DIR as PNG (150 dpi) and SVG"
    )
    p.add_argument(
        "--tables",
        metavar="DIR",
        help="also write the constants (median, 94%% interval, the paper's value) and the "
        "comparison into DIR as CSV and LaTeX",
    )
    force_option(p, "replace an existing --out (and --figures, --tables)")


def run(args) -> int:
    from ...workflows.report import write_report

    if args.demo:
        from ...base.paths import data_dir

        if args.campaign or args.fits:
            raise InputError("--demo runs on the bundled zhao2015-design; give no campaign")
        args.campaign = str(data_dir() / "zhao2015-design")
    if (args.campaign is None) == (not args.fits):
        raise InputError(
            "give a campaign (crater-infer report CAMPAIGN), saved fits (--fits a.nc b.nc)"
            " or --demo"
        )
    fits = load_fits(args.fits, "report", args) if args.fits else None
    if fits is None:
        campaign_laws(args.campaign, "report")
    path = write_report(
        args.campaign,
        [model(args, law) for law in names(args.models)],
        fits=fits,
        out=args.out,
        figures=args.figures,
        tables=args.tables,
        force=args.force,
        say=lambda line: print(f"crater-infer report: {line}", file=sys.stderr, flush=True),
        sampling=sampling(args),
    )
    print(path)
    return 0
