"""Atomic writes: a result appears whole or not at all, and never replaces one silently."""

import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError


def check_writable(path, force: bool = False) -> Path:
    """``path`` as a Path; an :class:`InputError` if it exists and ``force`` is not set."""
    path = Path(path)
    if path.exists() and not force:
        raise InputError(f"{path} exists; choose another name or pass --force to replace it")
    if not path.parent.exists():
        raise InputError(f"{path.parent} does not exist; create the folder first")
    return path


@contextmanager
def atomic_path(path, force: bool = False, directory: bool = False):
    """Yield a temporary path beside ``path``; on success move it into place.

    On any error the temporary file (or folder) is removed and ``path`` is untouched.
    """
    path = check_writable(path, force)
    parent = path.parent
    umask = os.umask(0)
    os.umask(umask)
    if directory:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
        os.chmod(tmp, 0o777 & ~umask)
    else:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
        os.close(fd)
        tmp = Path(name)
        os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        if directory:
            if path.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=parent))
                os.replace(path, old / path.name)
                os.replace(tmp, path)
                shutil.rmtree(old)
            else:
                os.replace(tmp, path)
        else:
            os.replace(tmp, path)
    except BaseException:
        if directory:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise


def jsonable(x):
    """NaN and inf as null, so the output is strict JSON."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
