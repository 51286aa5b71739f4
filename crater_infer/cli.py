"""The ``crater-infer`` command line."""

import argparse
import codecs
import contextlib
import json
import sys

from .errors import InputError, Interrupted
from .io import jsonable
from .sampling import (
    CALIBRATION,
    COMPARED,
    DEFAULTS,
    METHOD,
    METHOD_NAMES,
    PLANNED,
    REPORTED,
    command_line,
)

FAILED_DIAGNOSTICS = 3  # exit status of a fit that ran but failed its diagnostics


def constants() -> tuple[str, ...]:
    """Every constant ``predict`` takes: each registered law's, then the shared ones."""
    from . import physics as ph

    names = [n for law in ph.LAWS.values() for n in law.params]
    return tuple(dict.fromkeys([*names, *ph.SHARED_CONSTANTS]))


def _campaign_laws(path, command) -> None:
    """Run a campaign's own laws file (``[laws] file``), saying so."""
    from .campaign import campaign_laws_file, load_laws

    file = campaign_laws_file(path) if path else None
    if file is not None:
        print(f"crater-infer {command}: running the campaign's code: {file}", file=sys.stderr)
        load_laws(file)


def _parse_params(text):
    """``C=1.7,beta=0.16`` -> {"C": 1.7, "beta": 0.16}."""
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise InputError(
                f"--params: cannot read {item!r}; write name=value pairs, e.g. C=1.74,beta=0.17"
            ) from None
        if not sep:
            raise InputError(f"--params: {item!r} needs a value, e.g. {item}=1.0")
    return out


def _init(args) -> int:
    from .campaign.template import write_template

    folder = write_template(args.folder)
    print(
        f"wrote {folder}: impacts.csv (its headers and units), campaign.toml, materials.csv "
        f"and README.md (the columns); fill in impacts.csv, then crater-infer validate {folder}"
    )
    return 0


def _validate(args) -> int:
    from .campaign import read_campaign, summary

    if args.no_code:
        from .campaign import campaign_laws_file

        file = campaign_laws_file(args.path)
        if file is not None:
            print(
                f"crater-infer validate: not running the campaign's code ({file}, --no-code); "
                "its laws and observables are not checked",
                file=sys.stderr,
            )
    else:
        _campaign_laws(args.path, "validate")
    print(summary(read_campaign(args.path)))  # checked, not made a Dataset: no xarray
    return 0


def _simulate(args) -> int:
    from .campaign import simulate_campaign

    if args.old_law is not None:
        print("crater-infer simulate: --law is now --model (as in every command)", file=sys.stderr)
        args.model = args.old_law

    folder = simulate_campaign(
        args.out,
        args.model,
        _parse_params(args.params),
        design=args.design,
        seed=args.seed,
        force=args.force,
        title=args.title,
    )
    print(f"wrote {folder} (synthetic, law {args.model}, seed {args.seed})")
    return 0


def _names(text) -> tuple:
    """``a,b, c`` -> ("a", "b", "c"); nothing for None."""
    return tuple(s.strip() for s in (text or "").split(",") if s.strip())


def _progress(args) -> bool:
    """A progress bar when asked, else when standard error is a terminal."""
    return sys.stderr.isatty() if args.progress is None else args.progress


def _inputs(args) -> list:
    """The paths a command reads: ``--force`` never replaces them or a folder holding them."""
    out = []
    for name in ("campaign", "path", "design", "campaigns", "fits"):
        value = getattr(args, name, None)
        out += value if isinstance(value, list) else [value] if value else []
    return out


def _report(result, args, save) -> int:
    """Save ``result`` to ``--out`` if given, then print it as JSON or as a table."""
    if args.out:
        save(result, args.out, force=args.force, inputs=_inputs(args))
    if args.json:
        out = result.to_dict()
        if args.out:
            out["out"] = str(args.out)
        _print(json.dumps(jsonable(out)))
    else:
        _print(result.table())
        if args.out:
            print(f"saved {args.out}")
    return 0


def _fit(args) -> int:
    from .inference import FitResult, fit
    from .io import check_writable

    if args.out:
        check_writable(args.out, args.force, inputs=_inputs(args), kind="fit")
    for path in args.campaign:
        _campaign_laws(path, "fit")
    result = fit(
        args.campaign if len(args.campaign) > 1 else args.campaign[0],
        args.model,
        **_sampling(args),
        likelihood=args.likelihood,
        pool=_names(args.pool),
        eiv=args.eiv,
        progress=_progress(args),
        target_accept=args.target_accept,
    )
    status = _report(result, args, FitResult.save)
    return status if result.diagnostics["ok"] else FAILED_DIAGNOSTICS


def _compare(args) -> int:
    from .comparison import compare, save_comparison
    from .inference import load_fit
    from .io import check_writable

    if (args.campaign is None) == (not args.fits):
        raise InputError(
            "give a campaign (crater-infer compare CAMPAIGN --models ...) or saved fits "
            "(crater-infer compare --fits a.nc b.nc), not both"
        )
    if args.out:
        check_writable(args.out, args.force, directory=True, inputs=_inputs(args))
    models, criteria = _names(args.models), _names(args.criteria)
    fits = None
    if args.fits:
        from . import physics as ph

        fits = [load_fit(path) for path in args.fits]
        for f in fits:
            if f.spec.law not in ph.LAWS and f.attrs.get("campaign_laws_file"):
                _campaign_laws(f.attrs["campaign_laws_file"], "compare")
    else:
        _campaign_laws(args.campaign, "compare")
    result = compare(
        args.campaign,
        models,
        fits=fits,
        criteria=criteria,
        group=args.group,
        **_sampling(args),
        observables=_names(args.observables) or None,
        progress=_progress(args),
        likelihood=args.likelihood,
    )
    return _report(result, args, save_comparison)


def _report_command(args) -> int:
    from .inference import load_fit
    from .workflows.report import write_report

    if args.demo:
        from ._paths import data_dir

        if args.campaign or args.fits:
            raise InputError("--demo runs on the bundled zhao2015-design; give no campaign")
        args.campaign = str(data_dir() / "zhao2015-design")
    if (args.campaign is None) == (not args.fits):
        raise InputError(
            "give a campaign (crater-infer report CAMPAIGN), saved fits (--fits a.nc b.nc)"
            " or --demo"
        )
    fits = [load_fit(path) for path in args.fits] if args.fits else None
    if fits is None:
        _campaign_laws(args.campaign, "report")
    path = write_report(
        args.campaign,
        _names(args.models),
        fits=fits,
        out=args.out,
        figures=args.figures,
        tables=args.tables,
        force=args.force,
        say=lambda line: print(f"crater-infer report: {line}", file=sys.stderr, flush=True),
        **_sampling(args),
    )
    print(path)
    return 0


def _positive(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number")
    return v


def _calibrate(args) -> int:
    from .io import check_writable
    from .workflows.calibrate import calibrate

    check_writable(args.out, args.force, directory=True, inputs=_inputs(args))  # before any work
    if args.design:
        _campaign_laws(args.design, "calibrate")
    result = calibrate(
        args.model,
        args.n,
        design=args.design,
        method=args.method,
        observables=_names(args.observables) or None,
        seed=args.seed,
        chains=args.chains,
        draws=args.draws,
        prior_scale=args.prior_scale,
        noise_scale=args.noise_scale,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=_progress(args),
        say=lambda line: print(f"crater-infer calibrate: {line}", file=sys.stderr, flush=True),
    )
    result.save(args.out, force=args.force, inputs=_inputs(args))
    if result.summary["interrupted"]:
        raise Interrupted(
            f"interrupted; the {result.summary['n_ok']} finished simulations were saved in "
            f"{args.out} (summary.json marks them as interrupted)"
        )
    if args.json:
        _print(json.dumps(jsonable(result.summary), indent=2))
    else:
        print(result.table())
        print(f"wrote {args.out}")
    return 0 if result.passed else FAILED_DIAGNOSTICS


def _fit_many(args) -> int:
    from .workflows.batch import fit_many, summary_table

    for c in args.campaigns:
        _campaign_laws(c, "fit-many")
    summary = fit_many(
        args.campaigns,
        args.model,
        out=args.out,
        force=args.force,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=_progress(args),
        **_sampling(args),
    )
    _print(json.dumps(jsonable(summary), indent=2) if args.json else summary_table(summary))
    return 0 if all(r["ok"] for r in summary["campaigns"]) else FAILED_DIAGNOSTICS


def _range(text, what, example):
    """``1.5mm:5mm`` -> (0.0015, 0.005) in metres; each end needs its unit."""
    from .campaign.units import parse_quantity

    lo, sep, hi = (text or "").partition(":")
    if not sep:
        raise InputError(f"{what}: write a range low:high with units, e.g. {example}")
    for end in (lo, hi):
        try:
            float(end)
        except ValueError:
            continue
        raise InputError(f"{what} {text}: give each end its unit, e.g. {example}")
    return parse_quantity(lo, "length", what), parse_quantity(hi, "length", what)


def _design(args) -> int:
    from .workflows import design

    if args.demo:
        if args.campaign:
            raise InputError("--demo runs on the bundled quarter-demo; give no campaign")
        out = args.out or "design-demo"
        plan, verdicts = design.demo(
            out,
            budget=args.budget,
            force=args.force,
            say=lambda line: print(f"crater-infer design: {line}", file=sys.stderr, flush=True),
            seed=args.seed,
        )
        for name, r in verdicts.items():
            print(f"{name}: {r.verdict}")
        print(f"wrote {out}")
        return 0
    if not args.campaign or not args.out:
        raise InputError("give a campaign and --out plan.csv (or --demo)")
    from .inference import fit

    goal, *rest = args.goal
    param = rest[0] if rest else None
    if goal not in design.GOALS or len(rest) > 1:
        raise InputError(f"--goal {' '.join(args.goal)}: use discriminate, or constrain PARAM")
    if goal == "constrain" and param is None:
        raise InputError("--goal constrain needs the constant, e.g. --goal constrain beta")
    models = _names(args.models) or PLANNED
    from .io import check_writable

    check_writable(args.out, args.force, inputs=_inputs(args), kind="table")
    _campaign_laws(args.campaign, "design")
    D_range = _range(args.D, "--D", "1.5mm:5mm") if args.D else design.D_RANGE  # before any fit
    h_range = _range(args.h, "--h", "1cm:3m") if args.h else design.H_RANGE
    design.check_ranges(D_range, h_range)
    fits = {m: fit(args.campaign, m, observables=("Dc",), seed=args.seed) for m in models}
    plan = design.plan(
        fits,
        goal,
        budget=args.budget,
        param=param,
        liquids=_names(args.liquids) or None,
        grains=_names(args.grains) or None,
        D_range=D_range,
        h_range=h_range,
        seed=args.seed,
    )
    h_unit = design.header_unit(args.campaign)
    path = design.write_plan(plan, args.out, h_unit, force=args.force, inputs=_inputs(args))
    print(design.plan_table(plan, h_unit).to_string(index=False))
    for note in plan.notes:
        print(note)
    print(f"wrote {path}")
    return 0


def _cluster_options(p, default_workers) -> None:
    p.add_argument(
        "--workers",
        type=_whole(0),
        default=default_workers,
        help="worker processes of an embedded Dask cluster (0: in this process; "
        f"default {default_workers if default_workers is not None else 'one per core'})",
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on this Dask scheduler, e.g. tcp://host:8786"
    )
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)


def _fmt(value, unit=""):
    if value is None:
        return "n/a"
    if isinstance(value, str):
        return value
    return f"{value:.4g}{(' ' + unit) if unit else ''}"


def _one_impact(args):
    """The impact given by --liquid, --grain, --D and one of --E, --U, --h."""
    from .campaign import get_grain, get_liquid
    from .campaign.units import parse_quantity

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
    return get_liquid(args.liquid), get_grain(args.grain), D, given


def _parse_weights(text):
    """``sh=0.7,quarter=0.3`` -> {"sh": 0.7, "quarter": 0.3} (None: the stacking weights)."""
    if text is None:
        return None
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, value = item.rpartition("=")
        name = name.strip()
        try:
            weight = float(value)
        except ValueError:
            name = ""
        if not name:
            raise InputError(
                f"--weights: cannot read {item!r}; write model=weight pairs, "
                "e.g. sh=0.7,quarter=0.3"
            )
        if name in out:
            raise InputError(f"--weights names {name!r} twice; give each fit one weight")
        out[name] = weight
    return out


def _predict_from_fits(args) -> int:
    """``predict --fit``: the posterior predictive of fitted laws, stacked over several."""
    from pathlib import Path

    from .comparison.stacked import predict
    from .inference import load_fit
    from .io import check_writable
    from .workflows.predict_table import campaign_units, lines, one_impact, write_table

    if args.out and not args.impacts:
        raise InputError("--out writes the predictions of a plan: give --impacts PLAN.csv too")
    if args.impacts and any(getattr(args, n) is not None for n in ("liquid", "grain", "D")):
        raise InputError(
            "give the impacts either as --impacts PLAN.csv or as --liquid, "
            "--grain, --D and --h, not both"
        )
    given = [n for n in constants() if getattr(args, n) is not None]
    if given:
        raise InputError(
            f"--{given[0].replace('_', '-')} sets a constant; with --fit the constants are "
            "the fit's posterior: leave it out (or predict without --fit)"
        )
    if args.out:
        check_writable(args.out, args.force, inputs=[*args.fit, args.impacts], kind="table")
    from . import physics as ph

    loaded = [load_fit(path) for path in args.fit]
    for f in loaded:
        if f.spec.law not in ph.LAWS and f.attrs.get("campaign_laws_file"):
            _campaign_laws(f.attrs["campaign_laws_file"], "predict")
    laws = [f.spec.law for f in loaded]  # by law; two fits of one law by file too
    fits = {
        law if laws.count(law) == 1 else f"{law} ({Path(path).name})": f
        for law, path, f in zip(laws, args.fit, loaded)
    }
    if args.impacts:
        from .campaign import load_campaign

        _campaign_laws(args.impacts, "predict")
        impacts = load_campaign(args.impacts)
    else:
        liquid, grain, D, energy = _one_impact(args)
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
        _print(json.dumps(jsonable(out)))
        return 0
    _print("\n".join(lines(result, units)))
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


def _predict(args) -> int:
    from .campaign import predict_impact

    if args.fit:
        return _predict_from_fits(args)
    for name in ("impacts", "out", "weights"):
        if getattr(args, name) is not None:
            raise InputError(f"--{name} needs --fit FIT.nc (predictions from a fit)")
    liquid, grain, D, given = _one_impact(args)
    params = {n: getattr(args, n) for n in constants() if getattr(args, n) is not None}
    out = predict_impact(liquid, grain, D, law=args.model, params=params, width=args.width, **given)
    if args.json:
        _print(json.dumps(out))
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


SEED_MAX = 2**32 - 1  # seeds are 32-bit (JAX's and NumPy's keys)
DRAWS_MAX = 100_000  # a chain's draws are kept in memory, with their predictive draws


def _whole(low, high=None):
    """An argparse type: a whole number of at least ``low`` (and at most ``high``)."""

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below {low}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{value} is above the largest allowed, {high}")
        return value

    return parse


def _probability(text):
    """An argparse type: a number strictly between 0 and 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"{value:g} is not between 0 and 1 (e.g. 0.9)")
    return value


def _sampling(args) -> dict:
    """The keyword arguments of :func:`crater_infer.fit` from ``_sampling_options``."""
    return {
        "method": args.method,
        "chains": args.chains,
        "draws": args.draws,
        "warmup": args.warmup,
        "mcse": args.mcse or None,
        "seed": args.seed,
    }


def _fraction(text):
    """An argparse type: a number from 0 (inclusive) to 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{value:g} is not between 0 and 1 (e.g. 0.02)")
    return value


def _sampling_options(p) -> None:
    """The options ``fit`` and ``compare`` share: method, budget, seed."""
    d = DEFAULTS
    p.add_argument("--method", default=METHOD, choices=METHOD_NAMES)
    p.add_argument("--chains", type=_whole(1), default=d.chains)
    p.add_argument("--draws", type=_whole(10, DRAWS_MAX), default=d.draws)
    p.add_argument(
        "--warmup", type=_whole(0), default=d.warmup, help=f"NUTS warmup (default {d.warmup})"
    )
    p.add_argument(
        "--mcse",
        type=_fraction,
        default=d.mcse,
        help="NUTS stops once every posterior mean's Monte Carlo error is below this "
        f"fraction of its sd (--draws is the most; 0 draws them all; default {d.mcse})",
    )
    p.add_argument("--seed", type=_whole(0, SEED_MAX), default=0)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (and exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(laws: bool = True) -> argparse.ArgumentParser:  # noqa: PLR0915 (a listed exception)
    """The argument parser of ``crater-infer``; ``laws`` False leaves out ``predict``'s
    options of each law's constants (which need the law registry, and so JAX)."""
    parser = _Parser(
        prog="crater-infer",
        description="Bayesian inference and model comparison for drop-impact craters in sand.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "predict",
        help="predict the imprint of new impacts from fits (--fit), or at given constants",
    )
    p.add_argument(
        "--fit",
        action="append",
        default=[],
        metavar="FIT.nc",
        help="a saved fit (crater-infer fit --out); several are stacked by their weights",
    )
    p.add_argument(
        "--impacts",
        metavar="PLAN.csv",
        help="new impacts in the campaign format (e.g. a plan from crater-infer design)",
    )
    p.add_argument("--out", metavar="CSV", help="write the plan with the predictions (with --fit)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument(
        "--level", type=float, default=0.94, help="the predictive interval's probability (0.94)"
    )
    p.add_argument(
        "--weights",
        metavar="NAME=W,...",
        help="each fit's weight, e.g. sh=0.7,quarter=0.3 (default: the stacking weights)",
    )
    p.add_argument(
        "--draws", type=_whole(10, DRAWS_MAX), default=4000, help="posterior draws used (4000)"
    )
    p.add_argument(
        "--seed", type=_whole(0, SEED_MAX), default=0, help="random seed of the scatter draws"
    )
    p.add_argument("--liquid", help="registry liquid name, e.g. water")
    p.add_argument("--grain", help="registry grain name, e.g. glass-90um")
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
        type=float,
        default=0.5,
        help="width of the marble crossover in ln(D_m kappa) (default 0.5)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: with --fit each size in its campaign's unit (named "
        "beside it, e.g. mm) and E* in J; at given constants, SI values",
    )
    p.set_defaults(run=_predict)

    p = sub.add_parser("validate", help="check a campaign and summarise it")
    p.add_argument("path", help="a campaign CSV file or folder")
    p.add_argument(
        "--no-code",
        action="store_true",
        help="check the files without running the campaign's laws file ([laws] file)",
    )
    p.set_defaults(run=_validate, jax=False)  # reads and checks files: no JAX to set up

    p = sub.add_parser("init", help="write a campaign folder to fill in")
    p.add_argument("folder", help="the new campaign folder (never an existing one)")
    p.set_defaults(run=_init, jax=False)

    p = sub.add_parser("simulate", help="write a synthetic campaign from a crater law")
    p.add_argument("--model", default="sh", help="crater-diameter law (default sh)")
    p.add_argument("--law", dest="old_law", help=argparse.SUPPRESS)  # the flag's old name
    p.add_argument("--params", help="true constants, e.g. C=1.74,beta=0.17 (default: the paper's)")
    p.add_argument("--design", default="zhao2015", help="zhao2015 (default), small or narrow")
    p.add_argument("--seed", type=_whole(0, SEED_MAX), default=0, help="random seed (default 0)")
    p.add_argument("--out", required=True, help="campaign folder to write")
    p.add_argument("--title", help="campaign title")
    p.add_argument("--force", action="store_true", help="replace an existing folder")
    p.set_defaults(run=_simulate)

    p = sub.add_parser("fit", help="fit a crater law to a campaign")
    p.add_argument(
        "campaign",
        nargs="+",
        help="a campaign CSV file or folder; several are fitted together, each impact "
        "labelled with its campaign (--pool campaign gives each its own level)",
    )
    p.add_argument("--model", default="sh", help="crater-diameter law (default sh)")
    _sampling_options(p)
    p.add_argument("--likelihood", default="lognormal", choices=("lognormal", "student"))
    p.add_argument(
        "--pool",
        help="partial pooling of the prefactor by a column of the campaign: liquid, grain, "
        "session, a label of its own (operator, bed_batch, ...), several joined by commas; "
        "campaign, with several campaigns",
    )
    p.add_argument(
        "--eiv",
        action="store_true",
        help="errors in variables: true release heights and drop sizes latent where the "
        "campaign gives h_err or D_err",
    )
    p.add_argument(
        "--target-accept",
        type=_probability,
        default=DEFAULTS.target_accept,
        help="NUTS target acceptance",
    )
    p.add_argument("--out", help="write the ArviZ DataTree to this NetCDF file")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: when the terminal shows it)",
    )
    p.set_defaults(run=_fit)

    p = sub.add_parser("compare", help="compare crater laws on a campaign, or saved fits")
    p.add_argument("campaign", nargs="?", help="a campaign CSV file or folder")
    p.add_argument(
        "--fits",
        nargs="+",
        metavar="FIT.nc",
        help="compare these saved fits (crater-infer fit --out) instead of fitting",
    )
    p.add_argument("--models", default=",".join(COMPARED))
    p.add_argument("--criteria", default="loo,evidence", help="any of loo, logo, evidence")
    p.add_argument(
        "--likelihood",
        default="lognormal",
        choices=("lognormal", "student"),
        help="every model's (student: a few wild values pull the constants little)",
    )
    p.add_argument(
        "--group",
        choices=("liquid", "grain", "run"),
        help="leave-one-group-out by this label (implies logo; default liquid)",
    )
    _sampling_options(p)
    p.add_argument(
        "--observables",
        "--blocks",  # the option's former name
        dest="observables",
        help="compare on these observables only, e.g. Dc (default: all the campaign measured)",
    )
    p.add_argument("--out", help="folder for comparison.json and every fit's NetCDF")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    p.set_defaults(run=_compare)

    p = sub.add_parser("report", help="write a model-selection report (one HTML file)")
    p.add_argument("campaign", nargs="?", help="a campaign CSV file or folder")
    p.add_argument("--models", default=",".join(REPORTED))
    p.add_argument("--fits", nargs="+", metavar="FIT.nc", help="report on these saved fits")
    p.add_argument("--demo", action="store_true", help="run on the bundled zhao2015-design")
    _sampling_options(p)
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
    p.add_argument(
        "--force", action="store_true", help="replace an existing --out (and --figures, --tables)"
    )
    p.set_defaults(run=_report_command)

    p = sub.add_parser("calibrate", help="simulation-based calibration of a model")
    p.add_argument("--model", default="sh", help="the law to calibrate (default sh)")
    p.add_argument("--n", type=_whole(1), default=200, help="simulations (default 200)")
    p.add_argument("--design", help="campaign whose impacts are simulated (default quarter-demo)")
    p.add_argument(
        "--observables",
        "--blocks",  # the option's former name
        dest="observables",
        help="observables to simulate and fit, e.g. Dc,dc (default all)",
    )
    p.add_argument("--method", default=METHOD, choices=METHOD_NAMES)
    p.add_argument("--chains", type=_whole(1), default=CALIBRATION.chains)
    p.add_argument("--draws", type=_whole(10, DRAWS_MAX), default=CALIBRATION.draws)
    p.add_argument("--seed", type=_whole(0, SEED_MAX), default=0)
    p.add_argument(
        "--prior-scale",
        type=_positive,
        default=1.0,
        help="fit with priors this many times narrower than the simulated ones (a check)",
    )
    p.add_argument(
        "--noise-scale",
        type=_positive,
        default=1.0,
        help="simulate noise this many times the likelihood's (a check that must fail)",
    )
    _cluster_options(p, None)
    p.add_argument("--out", required=True, help="results folder (sbc.nc, summary.json, PNGs)")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=_calibrate)

    p = sub.add_parser("fit-many", help="fit one law to many campaigns (one compilation)")
    p.add_argument("campaigns", nargs="+", help="campaign CSV files or folders")
    p.add_argument("--model", required=True, help="crater-diameter law")
    _sampling_options(p)
    _cluster_options(p, 0)
    p.add_argument("--out", help="folder for every fit (NAME.nc) and summary.json")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=_fit_many)

    p = sub.add_parser("design", help="plan the impacts that would tell laws apart")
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
    p.add_argument("--budget", type=_whole(1), default=20, help="impacts to plan (default 20)")
    p.add_argument("--liquids", help="liquids the lab has (default: the campaign's)")
    p.add_argument("--grains", help="beds the lab has (default: the campaign's)")
    p.add_argument("--D", help="drop sizes, e.g. 1.5mm:5mm (the default)")
    p.add_argument("--h", help="release heights, e.g. 1cm:3m (the default)")
    p.add_argument("--seed", type=_whole(0, SEED_MAX), default=0)
    p.add_argument("--demo", action="store_true", help="plan and check it on quarter-demo")
    p.add_argument("--out", help="plan.csv (with --demo: a folder, default design-demo)")
    p.add_argument("--force", action="store_true", help="replace an existing --out")
    p.set_defaults(run=_design)
    return parser


_OUT = None  # where the result goes when standard output is kept for JSON


def _print(text) -> None:
    """Print a command's result (JSON or its table) on the real standard output."""
    print(text, file=_OUT or sys.stdout)


_PLAIN = {"±": "+-", "µ": "u", "−": "-", "×": "x", "≤": "<=", "≥": ">=", "→": "->", "·": "."}


def _plain(err):
    text = err.object[err.start : err.end]
    return "".join(_PLAIN.get(c, "?") for c in text), err.end


def _plain_text_where_needed() -> None:
    """On a terminal that cannot encode ± or µ (PYTHONIOENCODING=ascii, a Latin-1 locale),
    write them as +- and u rather than failing after the work is done."""
    codecs.register_error("crater_infer_plain", _plain)
    for stream in (sys.stdout, sys.stderr):
        try:
            "±µ".encode(stream.encoding or "ascii")
        except (UnicodeEncodeError, LookupError):
            with contextlib.suppress(AttributeError, ValueError):
                stream.reconfigure(errors="crater_infer_plain")


def main(argv=None) -> int:
    """Entry point: returns the exit status (2 on bad input, with a one-line message)."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not str(w).startswith("-")), None)
    try:
        args = build_parser(laws=command == "predict").parse_args(argv)
    except SystemExit as done:  # --help, or a bad option (already said in one line)
        return done.code
    from ._config import enable_compilation_cache, enable_x64

    _plain_text_where_needed()
    enable_x64()  # also for a campaign's laws file that imports JAX itself
    if getattr(args, "jax", True):
        enable_compilation_cache()
    with command_line():  # messages name the flags, not the Python arguments
        return _run(args)


INTERRUPTED, TERMINATED = 130, 143  # exit statuses after Ctrl-C (SIGINT) and SIGTERM
_terminated = False


def _on_sigterm(signum, frame):
    """SIGTERM (a scheduler, ``timeout``, ``kill``) handled as Ctrl-C is: what finished is
    kept and said; the exit status is 143."""
    import signal

    global _terminated
    _terminated = True
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one must not cut the saving
    raise KeyboardInterrupt


def _run(args) -> int:
    import signal

    global _terminated
    _terminated, before = False, None
    with contextlib.suppress(ValueError):  # not in the main thread: leave it as it is
        before = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _run_command(args)
    finally:
        if before is not None:
            signal.signal(signal.SIGTERM, before)


def _run_command(args) -> int:
    try:
        if getattr(args, "json", False):  # a campaign law's print must not break the JSON
            global _OUT
            _OUT = sys.stdout
            try:
                with contextlib.redirect_stdout(sys.stderr):
                    return args.run(args)
            finally:
                _OUT = None
        return args.run(args)
    except InputError as err:
        print(f"crater-infer {args.command}: error: {err}", file=sys.stderr)
        return 2
    except Interrupted as done:
        print(f"crater-infer {args.command}: {_stopped()}{done}", file=sys.stderr)
        return TERMINATED if _terminated else INTERRUPTED
    except KeyboardInterrupt:
        what = "terminated (SIGTERM)" if _terminated else "interrupted"
        print(f"crater-infer {args.command}: {what}; nothing was written", file=sys.stderr)
        return TERMINATED if _terminated else INTERRUPTED


def _stopped() -> str:
    return "terminated (SIGTERM): " if _terminated else ""


if __name__ == "__main__":
    sys.exit(main())
