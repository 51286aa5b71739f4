"""``crater-infer design``."""

import sys

from ...base.options import PLANNED, Model
from ...errors import InputError
from ..options import (
    campaign_laws,
    force_option,
    inputs,
    length_range,
    names,
    sampling,
    sampling_options,
    whole,
)

HELP = "plan the impacts that would tell laws apart"


def add_arguments(p) -> None:
    """The options of ``crater-infer design``."""
    p.add_argument("campaign", nargs="?", help="a campaign CSV file or folder")
    p.add_argument(
        "--goal",
        nargs="+",
        default=["discriminate"],
        metavar="GOAL",
        help="discriminate (the models), or constrain PARAM (e.g. constrain phi_c)",
    )
    planned = ",".join(PLANNED)
    p.add_argument("--models", default=planned, help=f"models to tell apart (default {planned})")
    p.add_argument("--budget", type=whole(1), default=20, help="impacts to plan (default 20)")
    p.add_argument("--liquids", help="liquids the lab has (default: the campaign's)")
    p.add_argument("--grains", help="beds the lab has (default: the campaign's)")
    p.add_argument("--D", help="drop sizes, e.g. 1.5mm:5mm (the default)")
    p.add_argument("--h", help="release heights, e.g. 1cm:3m (the default)")
    sampling_options(p)  # the fits of the models the plan tells apart
    p.add_argument("--demo", action="store_true", help="plan and check it on quarter-demo")
    p.add_argument("--out", help="plan.csv (with --demo: a folder, default design-demo)")
    force_option(p, "replace an existing --out")


def run(args) -> int:
    from ...workflows import design

    if args.demo:
        if args.campaign:
            raise InputError("--demo runs on the bundled quarter-demo; give no campaign")
        out = args.out or "design-demo"
        plan, verdicts = design.demo(
            out,
            budget=args.budget,
            force=args.force,
            say=lambda line: print(f"crater-infer design: {line}", file=sys.stderr, flush=True),
            sampling=sampling(args),
        )
        for name, r in verdicts.items():
            print(f"{name}: {r.verdict}")
        print(f"wrote {out}")
        return 0
    if not args.campaign or not args.out:
        raise InputError("give a campaign and --out plan.csv (or --demo)")
    from ...inference import fit

    goal, *rest = args.goal
    param = rest[0] if rest else None
    if goal not in design.GOALS or len(rest) > 1:
        raise InputError(f"--goal {' '.join(args.goal)}: use discriminate, or constrain PARAM")
    if goal == "constrain" and param is None:
        raise InputError("--goal constrain needs the constant, e.g. --goal constrain beta")
    models = names(args.models) or PLANNED
    from ...base.atomic import check_writable

    check_writable(args.out, args.force, inputs=inputs(args), kind="table")
    campaign_laws(args.campaign, "design")
    D_range = (
        length_range(args.D, "--D", "1.5mm:5mm") if args.D else design.D_RANGE
    )  # before any fit
    h_range = length_range(args.h, "--h", "1cm:3m") if args.h else design.H_RANGE
    design.check_ranges(D_range, h_range)
    liquids, grains = _materials_of(args)  # every name known before any fit
    most = len(liquids) * len(grains) * design.N_D * design.N_H
    if args.budget > most:  # as plan() would refuse it, before the fits
        raise InputError(
            f"--budget {args.budget} exceeds the {most:,} candidate impacts ({len(liquids)} "
            f"liquid(s) x {len(grains)} bed(s) x {design.N_D} drop sizes x {design.N_H} "
            "heights); plan fewer, or give more liquids and beds"
        )
    diameters = [Model(law, observables=("Dc",)) for law in models]
    fits = {m.law: fit(args.campaign, m, sampling=sampling(args)) for m in diameters}
    plan = design.plan(
        fits,
        goal,
        budget=args.budget,
        param=param,
        liquids=liquids,
        grains=grains,
        D_range=D_range,
        h_range=h_range,
        seed=args.seed,
    )
    h_unit = design.header_unit(args.campaign)
    path = design.write_plan(plan, args.out, h_unit, force=args.force, inputs=inputs(args))
    print(design.plan_table(plan, h_unit).to_string(index=False))
    for note in plan.notes:
        print(note)
    print(f"wrote {path}")
    return 0


def _materials_of(args) -> tuple:
    """The liquids and beds to plan with (default the campaign's), each checked against the
    campaign's own materials and the registry before any fitting."""
    import json

    from ...campaign import read_campaign
    from ...workflows.design import lab_materials

    campaign = read_campaign(args.campaign)
    known = json.loads(campaign.attrs["materials"])
    liquids = names(args.liquids) or sorted(set(map(str, campaign.impact["liquid"])))
    grains = names(args.grains) or sorted(set(map(str, campaign.impact["grain"])))
    lab_materials(known, liquids, grains)
    return liquids, grains
