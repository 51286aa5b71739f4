"""``crater-infer validate``."""

import sys

from ..options import (
    campaign_laws,
)

HELP = "check a campaign and summarise it"
NEEDS_JAX = False  # reads and checks files: no JAX to set up


def add_arguments(p) -> None:
    """The options of ``crater-infer validate``."""
    p.add_argument("path", help="a campaign CSV file or folder")
    p.add_argument(
        "--no-code",
        action="store_true",
        help="check the files without running the campaign's laws file ([laws] file)",
    )


def run(args) -> int:
    from ...campaign import read_campaign, summary

    if args.no_code:
        from ...campaign import campaign_laws_file

        file = campaign_laws_file(args.path)
        if file is not None:
            print(
                f"crater-infer validate: not running the campaign's code ({file}, --no-code); "
                "its laws and observables are not checked",
                file=sys.stderr,
            )
    else:
        campaign_laws(args.path, "validate")
    print(summary(read_campaign(args.path)))  # checked, not made a Dataset: no xarray
    return 0
