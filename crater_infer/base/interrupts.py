"""Ctrl-C and SIGTERM remembered, not only raised: a KeyboardInterrupt raised inside a
callback that swallows it (a finaliser or a library's hook, which Python reports as
"Exception ignored ...") is raised again at the next step a long command checks, so the
command stops as asked instead of finishing with status 0."""

_asked: list = []


def ask() -> None:
    """Remember that the user asked to stop (the command line's signal handlers call it)."""
    _asked.append(True)


def clear() -> None:
    """Forget it (a new command begins)."""
    _asked.clear()


def check() -> None:
    """Raise KeyboardInterrupt if a stop was asked and not yet acted on."""
    if _asked:
        raise KeyboardInterrupt
