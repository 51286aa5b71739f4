"""The error a user sees: one message naming what is wrong and how to fix it."""


class InputError(ValueError):
    """Bad user input (a file, a row, a column, a command-line value).

    The command line prints the message on one line and exits with status 2.
    """


class ResultKept(InputError):
    """A finished result could not go where it was asked to (a full disk, a name another
    run took meanwhile) and was kept elsewhere: ``kept`` is where."""

    def __init__(self, message, kept):
        super().__init__(message)
        self.kept = kept


class Interrupted(KeyboardInterrupt):
    """Ctrl-C after part of a long run was saved; the message says where."""


def excerpt(value, limit: int = 40) -> str:
    """A cell or name as a message shows it: quoted, control characters escaped, and cut
    to ``limit`` characters (a file's cell may be anything, of any length)."""
    text = str(value)
    return repr(text[:limit]) + ("..." if len(text) > limit else "")
