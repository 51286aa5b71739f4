"""The options and argument types the commands share, in one place: the checked
whole-number, probability and fraction types (a seed is 32-bit everywhere, a draw count
bounded), the sampling, output, progress and cluster option groups, and what a
command reads of them."""

import argparse
import sys
from pathlib import Path

from ..base.options import (
    COMPARED,
    DEFAULTS,
    LIKELIHOODS,
    METHOD_NAMES,
    REPORTED,
    WARMUP_MAX,
    Model,
    Sampling,
)
from ..errors import InputError

SEED_MAX = 2**32 - 1  # seeds are 32-bit (JAX's and NumPy's keys)
DRAWS_MAX = 100_000  # a chain's draws are kept in memory, with their predictive draws


def whole(low, high=None):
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


def _number(text) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def probability(text):
    """An argparse type: a number strictly between 0 and 1."""
    value = _number(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"{value:g} is not between 0 and 1 (e.g. 0.9)")
    return value


def fraction(text):
    """An argparse type: a number from 0 (inclusive) to 1."""
    value = _number(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{value:g} is not between 0 and 1 (e.g. 0.02)")
    return value


def positive(text):
    """An argparse type: a positive finite number."""
    value = _number(text)
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number")
    return value


def length_range(text, what, example):
    """``1.5mm:5mm`` -> (0.0015, 0.005) in metres; each end needs its unit."""
    from ..campaign.units import parse_quantity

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


def sampling_options(p, defaults=DEFAULTS) -> None:
    """The options every command that fits shares (the fields of
    :class:`~crater_infer.base.options.Sampling`): method, budget, MCSE target, target
    acceptance, seed."""
    d = defaults
    p.add_argument("--method", default=d.method, choices=METHOD_NAMES)
    p.add_argument("--chains", type=whole(1), default=d.chains)
    draws_option(p, d.draws)
    p.add_argument(
        "--warmup",
        type=whole(0, WARMUP_MAX),
        default=d.warmup,
        help=f"NUTS warmup (default {d.warmup}, at most {WARMUP_MAX:,})",
    )
    p.add_argument(
        "--mcse",
        type=fraction,
        default=d.mcse,
        help="NUTS stops once every posterior mean's Monte Carlo error is below this "
        f"fraction of its sd (--draws is the most; 0 draws them all; default {d.mcse})",
    )
    p.add_argument(
        "--target-accept",
        type=probability,
        default=d.target_accept,
        help=f"NUTS target acceptance (default {d.target_accept})",
    )
    p.add_argument(
        "--svi-steps",
        type=whole(1, DRAWS_MAX),
        default=d.svi_steps,
        help=f"SVI's optimisation steps (default {d.svi_steps})",
    )
    seed_option(p)


def sampling(args, progress: bool = False) -> Sampling:
    """The :class:`~crater_infer.base.options.Sampling` record of ``sampling_options``
    (``progress``: the fit's own progress bar)."""
    return Sampling(
        method=args.method,
        chains=args.chains,
        draws=args.draws,
        warmup=args.warmup,
        mcse=args.mcse or None,
        target_accept=args.target_accept,
        seed=args.seed,
        svi_steps=args.svi_steps,
        progress=progress,
    )


def model(args, law=None) -> Model:
    """The :class:`~crater_infer.base.options.Model` record of a command's model options
    (those it has: ``--model``, ``--likelihood``, ``--pool``, ``--eiv``, ``--observables``),
    for ``law`` where given (``compare``'s each)."""
    return Model(
        law=law if law is not None else getattr(args, "model", "sh"),
        likelihood=getattr(args, "likelihood", None) or "lognormal",
        pool=pool_entries(getattr(args, "pool", None)),
        eiv=bool(getattr(args, "eiv", False)),
        observables=names(getattr(args, "observables", None)) or None,
    )


def cluster_options(p, default_workers) -> None:
    p.add_argument(
        "--workers",
        type=whole(0),
        default=default_workers,
        help="worker processes of an embedded Dask cluster (0: in this process; "
        f"default {default_workers if default_workers is not None else 'one per core'})",
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on this Dask scheduler, e.g. tcp://host:8786"
    )
    progress_option(p)


def names(text) -> tuple:
    """``a,b, c`` -> ("a", "b", "c"); nothing for None."""
    return tuple(s.strip() for s in (text or "").split(",") if s.strip())


def pool_option(p) -> None:
    """``--pool``: what ``fit``, ``compare`` and ``calibrate`` pool, by a column of the
    campaign."""
    p.add_argument(
        "--pool",
        help="partial pooling of the prefactor by a column of the campaign: liquid, grain, "
        "session, a label of its own (operator, bed_batch, ...), several joined by commas; "
        "campaign, with several campaigns; LABEL:OBS[,OBS] pools a measurement scale of "
        "those sizes instead (session:Dc: each session's D_c scale, a camera recalibrated)",
    )


SIZE_NAMES = ("Dc", "dc", "Dg")  # what a pooled measurement scale may name on the line


def pool_entries(text) -> tuple:
    """``--pool`` as ``pool=`` takes it: ``session,liquid`` -> ("session", "liquid");
    ``session:Dc,Dg,liquid`` -> ("session:Dc,Dg", "liquid") (the sizes after a colon are
    the scale's, up to the next label)."""
    out: list[str] = []
    for item in names(text):
        if item in SIZE_NAMES and out and ":" in out[-1]:
            out[-1] += f",{item}"
        else:
            out.append(item)
    return tuple(out)


def progress(args) -> bool:
    """A progress bar when asked, else when standard error is a terminal."""
    return sys.stderr.isatty() if args.progress is None else args.progress


def inputs(args) -> list:
    """The paths a command reads: ``--force`` never replaces them or a folder holding them."""
    out = []
    for name in ("campaign", "path", "design", "campaigns", "fits"):
        value = getattr(args, name, None)
        out += value if isinstance(value, list) else [value] if value else []
    return out


def campaign_laws(path, command) -> None:
    """Run a campaign's own laws file (``[laws] file``), saying so."""
    from ..campaign import campaign_laws_file, load_laws

    file = campaign_laws_file(path) if path else None
    if file is not None:
        print(f"crater-infer {command}: running the campaign's code: {file}", file=sys.stderr)
        load_laws(file)


def load_fits(paths, command, args=None) -> list:
    """Saved fits (``fit --out``), each fit's campaign laws file run first where its law
    is the campaign's own; a model option among ``args`` is refused (each fit keeps the
    model it was made with)."""
    from .. import physics as ph
    from ..inference import load_fit

    given = [
        flag
        for flag, value in (
            ("--likelihood", getattr(args, "likelihood", None) not in (None, "lognormal")),
            ("--pool", getattr(args, "pool", None)),
            ("--observables", getattr(args, "observables", None)),
        )
        if value
    ]
    if given:
        raise InputError(
            f"{given[0]} is for the fits {command} makes; saved fits (--fits) keep the model "
            f"each was made with: leave {given[0]} out, or refit with crater-infer fit "
            f"... {given[0]} ... --out FIT.nc"
        )
    laws = {"compare": COMPARED, "report": REPORTED}.get(command)
    if laws and getattr(args, "models", None) not in (None, ",".join(laws)):
        raise InputError(
            f"--models names the laws {command} fits; saved fits (--fits) are taken as "
            "given: name only the files of the laws to weigh, and leave --models out"
        )

    for path in paths:
        law, campaign = _recorded_law(path)
        if law is None or law in ph.LAWS or not campaign:
            continue  # a shipped law, or a file load_fit names as what it is
        if not Path(campaign).is_dir():
            raise InputError(
                f"{path}: its law {law!r} is its campaign's own, defined in the campaign's "
                f"laws file, and the campaign {campaign} is not there; put it back (or "
                "register the law in Python first)"
            )
        campaign_laws(campaign, command)  # the campaign's laws file, checked as at fit time
    return [load_fit(path) for path in paths]


def _recorded_law(path) -> tuple:
    """(the law, the campaign folder) a fit file records, read from its attributes alone,
    or (None, None) where it is not a regular NetCDF file."""
    import os
    import stat

    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return None, None
        import netCDF4

        with netCDF4.Dataset(path) as nc:
            a = {k: nc.getncattr(k) for k in ("model", "campaign_path") if k in nc.ncattrs()}
    except (OSError, RuntimeError, ValueError):
        return None, None
    return a.get("model"), a.get("campaign_path")


def observables_option(p, help) -> None:
    """``--observables``: e.g. ``Dc,dc``."""
    p.add_argument("--observables", help=help)


def name_values(text, flag, example, what="name=value") -> dict:
    """``C=1.7,beta=0.16`` -> {"C": 1.7, "beta": 0.16}: the one reader of the command
    line's ``name=value`` lists (``--params``, ``--weights``); ``flag`` and ``example``
    (a list as it should be written) for its errors; ``what``, the pairs' words."""
    out: dict = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, value = (s.strip() for s in item.rpartition("="))
        if not sep or not value:
            raise InputError(f"{flag}: {item!r} needs a value, e.g. {item.rstrip('=')}=1.0")
        try:
            number = float(value)
        except ValueError:
            name = ""
        if not name:
            raise InputError(f"{flag}: cannot read {item!r}; write {what} pairs, e.g. {example}")
        if name in out:
            raise InputError(f"{flag} names {name!r} twice; give each one value")
        out[name] = number
    return out


def parse_params(text):
    """``--params C=1.7,beta=0.16`` -> {"C": 1.7, "beta": 0.16}."""
    return name_values(text, "--params", "C=1.74,beta=0.17")


def json_option(p, help="print one JSON object") -> None:
    """``--json``: the result as one JSON object on standard output."""
    p.add_argument("--json", action="store_true", help=help)


def force_option(p, help="replace an existing --out") -> None:
    """``--force``: replace what crater-infer wrote before (never an input, nor another's file)."""
    p.add_argument("--force", action="store_true", help=help)


def progress_option(p) -> None:
    """``--progress`` / ``--no-progress``: a progress bar (default: when the terminal shows it)."""
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: when the terminal shows it)",
    )


def seed_option(p, help=None) -> None:
    """``--seed``: a 32-bit whole number (JAX's and NumPy's keys), 0 by default."""
    p.add_argument("--seed", type=whole(0, SEED_MAX), default=0, help=help)


def draws_option(p, default, help=None) -> None:
    """``--draws``: at least 10, at most :data:`DRAWS_MAX`."""
    p.add_argument("--draws", type=whole(10, DRAWS_MAX), default=default, help=help)


def likelihood_option(p, help="the scatter's law (student: a few wild values pull the "
                      "constants little)") -> None:  # fmt: skip
    """``--likelihood``: lognormal (the default) or student."""
    p.add_argument("--likelihood", default="lognormal", choices=LIKELIHOODS, help=help)
