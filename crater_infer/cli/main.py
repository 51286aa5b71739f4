"""``crater-infer``: the parser made from the registry of commands, and the run of one.

A command is one module of :mod:`crater_infer.cli.commands` (``HELP``,
``add_arguments(parser)``, ``run(args)``, and optionally ``NEEDS_JAX = False``) and one
line of :data:`COMMANDS`. Modules are imported when the parser is built, and import
nothing heavy at their top: each ``run`` imports what it needs.
"""

import argparse
import contextlib
import importlib
import sys

from ..base import interrupts
from ..base.options import command_line
from ..errors import InputError, Interrupted
from . import output
from .status import BAD_INPUT, INTERRUPTED, TERMINATED

COMMANDS = {  # name: module under crater_infer.cli.commands, in the order --help lists them
    "predict": "predict",
    "validate": "validate",
    "init": "init",
    "simulate": "simulate",
    "fit": "fit",
    "compare": "compare",
    "report": "report",
    "calibrate": "calibrate",
    "fit-many": "fit_many",
    "design": "design",
}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (and exit status 2)."""

    def error(self, message):
        self.exit(BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(laws: bool = True) -> argparse.ArgumentParser:
    """The argument parser of ``crater-infer``; ``laws`` False leaves out ``predict``'s
    options of each law's constants (which need the law registry, and so JAX)."""
    parser = _Parser(
        prog="crater-infer",
        description="Bayesian inference and model comparison for drop-impact craters in sand.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, module in COMMANDS.items():
        command = importlib.import_module(f"{__package__}.commands.{module}")
        p = sub.add_parser(name, help=command.HELP)
        if name == "predict":
            command.add_arguments(p, laws=laws)
        else:
            command.add_arguments(p)
        p.set_defaults(run=command.run, jax=getattr(command, "NEEDS_JAX", True))
    return parser


def main(argv=None) -> int:
    """Entry point: returns the exit status (2 on bad input, with a one-line message)."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not str(w).startswith("-")), None)
    try:
        args = build_parser(laws=command == "predict").parse_args(argv)
    except SystemExit as done:  # --help, or a bad option (already said in one line)
        return done.code if isinstance(done.code, int) else 0
    from ..base.config import enable_compilation_cache, enable_x64

    output.plain_text_where_needed()
    expected_warnings()
    enable_x64()  # also for a campaign's laws file that imports JAX itself
    if args.jax:
        enable_compilation_cache()
    with command_line():  # messages name the flags, not the Python arguments
        return _run(args)


def console() -> int:
    """The ``crater-infer`` program: :func:`main`, then the process ends without collecting
    its objects one by one. The interpreter's last garbage collection of a report's figures,
    trees and compiled programs takes 0.4-0.8 s; frozen, they are left to the operating
    system, which frees them at once. Every file is closed by then (each write closes its
    own), and exit handlers still run."""
    import gc

    code = main()
    gc.freeze()
    return code


def expected_warnings() -> None:
    """The warnings the package expects, said in its own words or not at all: numpy's
    floating-point RuntimeWarnings (an overflow in a prior's tail, a log of zero in an
    unmeasured cell: the fit's checks say what matters), and JAX's multi-line warning
    that its compiled-program cache could not be written, said once in one line."""
    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    shown = warnings.showwarning
    said: list[str] = []

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if "compilation cache" in text or "persistent cache" in text:
            if not said:
                said.append(text)
                first = text.strip().splitlines()[0][:160]
                print(
                    "crater-infer: compiled programs could not be kept in the cache "
                    f"({first}); they are compiled again next time",
                    file=sys.stderr,
                )
            return
        shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


_terminated = False


def _on_sigterm(signum, frame):
    """SIGTERM (a scheduler, ``timeout``, ``kill``) handled as Ctrl-C is: what finished is
    kept and said; the exit status is 143."""
    import signal

    global _terminated
    _terminated = True
    interrupts.ask()
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one must not cut the saving
    raise KeyboardInterrupt


def _on_sigint(signum, frame):
    """Ctrl-C: raised, and remembered (:mod:`crater_infer.base.interrupts`)."""
    interrupts.ask()
    raise KeyboardInterrupt


def _run(args) -> int:
    import signal

    global _terminated
    _terminated, before, before_int = False, None, None
    interrupts.clear()
    with contextlib.suppress(ValueError):  # not in the main thread: leave it as it is
        before = signal.signal(signal.SIGTERM, _on_sigterm)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            before_int = signal.signal(signal.SIGINT, _on_sigint)
    try:
        return _run_command(args)
    finally:
        if before is not None:
            signal.signal(signal.SIGTERM, before)
        if before_int is not None:
            signal.signal(signal.SIGINT, before_int)


def _run_command(args) -> int:
    try:
        if getattr(args, "json", False):  # a campaign law's print must not break the JSON
            with output.json_held():
                return args.run(args)
        return args.run(args)
    except InputError as err:
        print(f"crater-infer {args.command}: error: {err}", file=sys.stderr)
        return BAD_INPUT
    except Interrupted as done:
        print(f"crater-infer {args.command}: {_stopped()}{done}", file=sys.stderr)
        return TERMINATED if _terminated else INTERRUPTED
    except KeyboardInterrupt:
        what = "terminated (SIGTERM)" if _terminated else "interrupted"
        print(f"crater-infer {args.command}: {what}; nothing was written", file=sys.stderr)
        return TERMINATED if _terminated else INTERRUPTED


def _stopped() -> str:
    return "terminated (SIGTERM): " if _terminated else ""
