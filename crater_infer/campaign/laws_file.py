"""A campaign's own crater laws: the Python file named by ``[laws] file`` in campaign.toml."""

import contextlib
import importlib.util
import sys
import traceback
from pathlib import Path

from .. import physics as ph
from ..errors import InputError
from .load import laws_file, locate, member, read_toml


def campaign_laws_file(path) -> Path | None:
    """The laws file a campaign (a folder or CSV path) names, or None."""
    _, folder = locate(path)
    toml = member(folder, "campaign.toml") if folder is not None else None
    return None if toml is None else laws_file(folder, read_toml(toml))


def load_laws(path) -> list[str]:
    """Run a campaign's laws file (it calls ``crater_infer.register_law``); the names it added.

    ``path`` is the campaign (folder) or the laws file itself. This runs the campaign's
    code, with the rights of the caller: load only campaigns you trust. Loading the same
    file again replaces the laws it registered before.
    """
    path = Path(path)
    file = path if path.suffix == ".py" else campaign_laws_file(path)
    if file is None:
        return []
    file = file.resolve()
    before = dict(ph.LAWS)
    name = f"crater_infer_campaign_laws_{abs(hash(str(file)))}"
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise InputError(f"{file}: cannot be read as a Python file; name it laws.py")
    module = importlib.util.module_from_spec(spec)
    try:
        # the campaign's code prints to standard error: standard output may be JSON
        with ph.laws.registering_from(str(file)), contextlib.redirect_stdout(sys.stderr):
            spec.loader.exec_module(module)
    except SystemExit as err:
        raise InputError(
            f"{file}: the campaign's laws file called sys.exit({err.code!r}); a laws file "
            "only registers laws: remove the call"
        ) from None
    except InputError as err:
        raise InputError(f"{file}{_line(err, file)}: {err}") from None
    except Exception as err:  # noqa: BLE001  (the user's code: where it failed, in one line)
        raise InputError(
            f"{file}{_line(err, file)}: the campaign's laws file failed: "
            f"{type(err).__name__}: {err}"
        ) from None
    finally:
        sys.modules.pop(name, None)
    return [n for n, law in ph.LAWS.items() if before.get(n) is not law]


def _line(err, file) -> str:
    """ ", line N": the line of the campaign's file where ``err`` was raised, if known."""
    frames = [f for f in traceback.extract_tb(err.__traceback__) if f.filename == str(file)]
    return f", line {frames[-1].lineno}" if frames else ""
