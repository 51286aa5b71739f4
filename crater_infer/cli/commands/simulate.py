"""``crater-infer simulate``."""

from ..options import (
    force_option,
    parse_params,
    seed_option,
)

HELP = "write a synthetic campaign from a crater law"


def add_arguments(p) -> None:
    """The options of ``crater-infer simulate``."""
    p.add_argument("--model", default="sh", help="crater-diameter law (default sh)")
    p.add_argument("--params", help="true constants, e.g. C=1.74,beta=0.17 (default: the paper's)")
    p.add_argument("--design", default="zhao2015", help="zhao2015 (default), small or narrow")
    seed_option(p, "random seed (default 0)")
    p.add_argument("--out", required=True, help="campaign folder to write")
    p.add_argument("--title", help="campaign title")
    force_option(p, "replace an existing folder")


def run(args) -> int:
    from ...campaign import simulate_campaign

    folder = simulate_campaign(
        args.out,
        args.model,
        parse_params(args.params),
        design=args.design,
        seed=args.seed,
        force=args.force,
        title=args.title,
    )
    print(f"wrote {folder} (synthetic, law {args.model}, seed {args.seed})")
    return 0
