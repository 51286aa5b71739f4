"""``crater-infer predict``."""

import json
import sys

from ...base.atomic import jsonable
from ...base.numbers import number
from ...errors import InputError
from ..options import (
    campaign_laws,
    draws_option,
    force_option,
    json_option,
    load_fits,
    name_values,
    positive,
    probability,
    seed_option,
)
from ..output import show

HELP = "predict the imprint of new impacts from fits (--fit), or at given constants"


def add_arguments(p, laws: bool = True) -> None:
    """The options of ``crater-infer predict``."""
    p.add_argument(
        "--fit",
        action="append",
        default=[],
        metavar="FIT.nc",
        help="a saved fit (crater-infer fit --out); several are stacked by their weights",
    )
    p.add_argument(
        "--impacts",
        metavar="PLAN",
        help="new impacts in the campaign format, a CSV or a folder with its own "
        "materials.csv (e.g. a plan from crater-infer design); its liquids and beds may be "
        "any the fits' campaigns defined",
    )
    p.add_argument("--out", metavar="CSV", help="write the plan with the predictions (with --fit)")
    force_option(p, "replace an existing --out file")
    p.add_argument(
        "--level",
        type=probability,
        default=0.94,
        help="the predictive interval's probability (0.94)",
    )
    p.add_argument(
        "--weights",
        metavar="NAME=W,...",
        help="each fit's weight, e.g. sh=0.7,quarter=0.3 (default: the stacking weights)",
    )
    draws_option(
        p,
        None,
        "posterior draws used (default: as many as bring the intervals' endpoints within 1%% "
        "of their width in Monte Carlo error, said in the notes)",
    )
    seed_option(p, "random seed of the scatter draws")
    p.add_argument(
        "--liquid", help="liquid name, e.g. water (the registry's or, with --fit, the fit's own)"
    )
    p.add_argument(
        "--grain", help="grain name, e.g. glass-90um (the registry's or, with --fit, the fit's own)"
    )
    p.add_argument("--D", help="drop diameter, e.g. 3.1mm (bare numbers are SI)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--E", help="impact energy, e.g. 6e-5J")
    how.add_argument("--U", help="impact velocity, e.g. 2.5m/s")
    how.add_argument("--h", help="release height (converted with air drag), e.g. 0.5m")
    p.add_argument("--model", default="sh", help="crater-diameter law (default sh)")
    for name in constants() if laws else ():
        p.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=float,
            help=f"value of {name} (default: the paper's, where it gives one)",
        )
    p.add_argument(
        "--width",
        type=positive,
        help="width of the marble crossover in ln(D_m kappa) (default 0.5; with --fit, "
        "the fit's own)",
    )
    json_option(
        p,
        "print one JSON object: with --fit each size in its campaign's unit (named "
        "beside it, e.g. mm) and E* in J; at given constants, SI values",
    )


def _fmt(value, unit=""):
    if isinstance(value, str):
        return value
    shown = number(value, ".4g", missing="n/a")
    return f"{shown} {unit}" if unit and value is not None else shown


def _one_impact(args, materials=None):
    """The impact given by --liquid, --grain, --D and one of --E, --U, --h; the liquid and
    bed from ``materials`` (those the fits' campaigns defined), else the registry."""
    from ...campaign import get_grain, get_liquid
    from ...campaign.units import parse_quantity

    missing = [f"--{n}" for n in ("liquid", "grain", "D") if getattr(args, n) is None]
    energy = [n for n in ("E", "U", "h") if getattr(args, n) is not None]
    if missing or len(energy) != 1:
        where = " or --impacts PLAN.csv" if args.fit else ""
        raise InputError(
            f"give the impact: --liquid, --grain, --D and one of --E, --U, --h{where} "
            f"({'missing ' + ', '.join(missing) if missing else 'give exactly one energy'})"
        )
    given = {
        "E": parse_quantity(args.E, "energy", "--E") if args.E is not None else None,
        "U": parse_quantity(args.U, "velocity", "--U") if args.U is not None else None,
        "h": parse_quantity(args.h, "length", "--h") if args.h is not None else None,
    }
    D = parse_quantity(args.D, "length", "--D")
    materials = materials or {"liquid": {}, "grain": {}}
    liquid = get_liquid(args.liquid, materials["liquid"])
    return liquid, get_grain(args.grain, materials["grain"]), D, given


def _parse_weights(text):
    """``sh=0.7,quarter=0.3`` -> {"sh": 0.7, "quarter": 0.3} (None: the stacking weights)."""
    if text is None:
        return None
    return name_values(text, "--weights", "sh=0.7,quarter=0.3", "model=weight")


def _predict_from_fits(args) -> int:
    """``predict --fit``: the posterior predictive of fitted laws, stacked over several."""
    from pathlib import Path

    from ...base.atomic import check_writable
    from ...campaign.materials import merge_materials
    from ...comparison.stacked import predict
    from ...inference.fit_file import fit_materials
    from ...workflows.predict_table import campaign_units, lines, one_impact, write_table

    if args.out and not args.impacts:
        raise InputError("--out writes the predictions of a plan: give --impacts PLAN.csv too")
    if args.impacts and any(getattr(args, n) is not None for n in ("liquid", "grain", "D")):
        raise InputError(
            "give the impacts either as --impacts PLAN.csv or as --liquid, "
            "--grain, --D and --h, not both"
        )
    if args.width is not None:
        raise InputError(
            "--width is the fit's own (the marble crossover it was fitted with): leave it out "
            "with --fit"
        )
    given = [n for n in constants() if getattr(args, n) is not None]
    if given:
        raise InputError(
            f"--{given[0].replace('_', '-')} sets a constant; with --fit the constants are "
            "the fit's posterior: leave it out (or predict without --fit)"
        )
    if args.out:
        check_writable(args.out, args.force, inputs=[*args.fit, args.impacts], kind="table")
    loaded = load_fits(args.fit, "predict")
    laws = [f.spec.law for f in loaded]  # by law; two fits of one law by file too
    fits = {
        law if laws.count(law) == 1 else f"{law} ({Path(path).name})": f
        for law, path, f in zip(laws, args.fit, loaded)
    }
    known = fit_materials(loaded)  # the liquids and beds of the fits' campaigns
    if args.impacts:
        from ...campaign import load_campaign

        campaign_laws(args.impacts, "predict")
        impacts = load_campaign(args.impacts, known)
    else:
        liquid, grain, D, energy = _one_impact(args, merge_materials(known))
        impacts = one_impact(liquid, grain, D, **energy)
    weights = _parse_weights(args.weights)
    result = predict(
        fits,
        impacts,
        weights=weights,
        level=args.level,
        draws=args.draws,
        seed=args.seed,
        progress=_every_tenth("predict", "impacts"),
    )
    units = campaign_units(loaded[0])
    if args.out:
        write_table(
            result,
            Path(args.impacts),
            impacts,
            args.out,
            units,
            force=args.force,
            inputs=[*args.fit, args.impacts],
        )
    if args.json:
        out = result.to_dict(units)
        if args.out:
            out["out"] = str(args.out)
        show(json.dumps(jsonable(out)))
        return 0
    show("\n".join(lines(result, units)))
    if args.out:
        print(f"saved {args.out}")
    return 0


def _every_tenth(command, what):
    """A progress callback ``(done, total)`` saying each tenth of the work on standard error."""
    said = [0]

    def say(done, total):
        tenth = 10 * done // total
        if tenth > said[0] or done == total:
            said[0] = tenth
            print(
                f"crater-infer {command}: {done:,} of {total:,} {what}", file=sys.stderr, flush=True
            )

    return say


def constants() -> tuple[str, ...]:
    """Every constant ``predict`` takes: each registered law's, then the shared ones."""
    from ... import physics as ph

    names = [n for law in ph.LAWS.values() for n in law.params]
    return tuple(dict.fromkeys([*names, *ph.SHARED_CONSTANTS]))


def run(args) -> int:
    from ...campaign import predict_impact

    if args.fit:
        return _predict_from_fits(args)
    for name in ("impacts", "out", "weights"):
        if getattr(args, name) is not None:
            raise InputError(f"--{name} needs --fit FIT.nc (predictions from a fit)")
    liquid, grain, D, given = _one_impact(args)
    params = {n: getattr(args, n) for n in constants() if getattr(args, n) is not None}
    width = 0.5 if args.width is None else args.width
    out = predict_impact(liquid, grain, D, law=args.model, params=params, width=width, **given)
    if args.json:
        show(json.dumps(out))
        return 0
    print(
        f"{out['liquid']} drop, D = {_fmt(out['D'] * 1e3, 'mm')}, on {out['grain']}; "
        f"law {out['law']} ({', '.join(f'{k}={v:g}' for k, v in out['params'].items())})"
    )
    rows = [
        ("E", out["E"], "J"),
        ("U", out["U"], "m/s"),
        ("h", out["h"] if out["h"] is not None else "unreachable by free fall", "m"),
        ("Dc", out["Dc"] * 1e3, "mm"),
        ("dc", out["dc"] * 1e3, "mm"),
        ("Dg", None if out["Dg"] is None else out["Dg"] * 1e3, "mm"),
        ("E*", out["Estar"], "J"),
        ("regime", out["regime"], ""),
        ("f", out["f"], ""),
        ("We", out["We"], ""),
        ("Re", out["Re"], ""),
        ("Fr^-1", out["Fr_inv"], ""),
        ("Pi", out["Pi"], ""),
    ]
    for name, value, unit in rows:
        print(f"  {name:<7}{_fmt(value, unit)}")
    if out["Dg"] is None:
        print("  (Dg: the liquid-marble model holds only below E*)")
    return 0
