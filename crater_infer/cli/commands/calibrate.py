"""``crater-infer calibrate``."""

import json
import sys

from ...base.atomic import jsonable
from ...base.options import CALIBRATION
from ...errors import Interrupted
from ..options import (
    campaign_laws,
    cluster_options,
    force_option,
    inputs,
    json_option,
    model,
    observables_option,
    pool_option,
    positive,
    progress,
    sampling,
    sampling_options,
    whole,
)
from ..output import show
from ..status import FAILED_CHECKS

HELP = "simulation-based calibration of a model"


def add_arguments(p) -> None:
    """The options of ``crater-infer calibrate``."""
    p.add_argument("--model", default="sh", help="the law to calibrate (default sh)")
    p.add_argument("--n", type=whole(1), default=200, help="simulations (default 200)")
    p.add_argument("--design", help="campaign whose impacts are simulated (default quarter-demo)")
    observables_option(p, "observables to simulate and fit, e.g. Dc,dc (default all)")
    pool_option(p)
    sampling_options(p, CALIBRATION)  # each simulation's fit (2 x 500 draws by default)
    p.add_argument(
        "--prior-scale",
        type=positive,
        default=1.0,
        help="fit with priors this many times narrower than the simulated ones (a check)",
    )
    p.add_argument(
        "--noise-scale",
        type=positive,
        default=1.0,
        help="simulate noise this many times the likelihood's (a check that must fail)",
    )
    cluster_options(p, None)
    p.add_argument("--out", required=True, help="results folder (sbc.nc, summary.json, PNGs)")
    force_option(p, "replace an existing --out folder")
    json_option(p, "print the summary as JSON")


def run(args) -> int:
    from ...base.atomic import check_writable
    from ...workflows.calibrate import calibrate

    check_writable(args.out, args.force, directory=True, inputs=inputs(args))  # before any work
    if args.design:
        campaign_laws(args.design, "calibrate")
    result = calibrate(
        model(args),
        args.n,
        design=args.design,
        sampling=sampling(args),
        prior_scale=args.prior_scale,
        noise_scale=args.noise_scale,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=progress(args),
        say=lambda line: print(f"crater-infer calibrate: {line}", file=sys.stderr, flush=True),
    )
    result.save(args.out, force=args.force, inputs=inputs(args))
    if result.summary["interrupted"]:
        raise Interrupted(
            f"interrupted; the {result.summary['n_ok']} finished simulations were saved in "
            f"{args.out} (summary.json marks them as interrupted)"
        )
    if args.json:
        show(json.dumps(jsonable(result.summary), indent=2))
    else:
        print(result.table())
        print(f"wrote {args.out}")
    return 0 if result.passed else FAILED_CHECKS
