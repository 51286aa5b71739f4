"""The ``crater-infer`` command line: one module per command (``commands/``), their shared
options and argument types (``options``), how a result is shown (``output``) and the exit
statuses (``status``); ``main`` builds the parser from the registry and runs a command."""

from .main import COMMANDS, build_parser, console, main

__all__ = ["COMMANDS", "build_parser", "console", "main"]
