"""Atomic writes: a result appears whole or not at all, and never replaces one silently."""

import glob
import math
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError


def check_writable(path, force: bool = False, directory: bool = False) -> Path:
    """``path`` as a Path, if a result can be written there (checked before any work).

    An :class:`InputError` if it exists and ``force`` is not set, if it is a folder where
    a file goes (or a file where a folder goes), or if its folder is missing or cannot be
    written.
    """
    path = Path(path)
    if path.exists() and not force:
        raise InputError(f"{path} exists; choose another name or pass --force to replace it")
    if path.exists() and path.is_dir() != directory:
        what = "a folder" if path.is_dir() else "a file"
        raise InputError(
            f"{path} is {what}; --force replaces only {'a folder' if directory else 'a file'} "
            "of results: choose another name"
        )
    if not path.parent.is_dir():
        raise InputError(f"{path.parent} does not exist; create the folder first")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise InputError(f"{path.parent} cannot be written; choose a folder you can write to")
    return path


_TAG = "crater-infer"  # temporary names: .NAME.crater-infer-PID.XXXX[.tmp], .old. for swaps


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def clean_stale(path) -> None:
    """Remove what a killed write left beside ``path``; put back a result it moved aside.

    Only leftovers of processes that no longer run are touched. A previous result that a
    killed write had moved aside (``.old.``) is restored if nothing has replaced it.
    """
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.name)}\.{_TAG}-(\d+)\.(old\.)?")
    stale = []
    for p in path.parent.glob(f".{glob.escape(path.name)}.{_TAG}-*"):
        m = pattern.match(p.name)
        if m and not _alive(int(m.group(1))):
            stale.append((not m.group(2), p))  # the moved-aside results first
    for _, p in sorted(stale):
        previous = p / path.name
        if p.is_dir() and previous.exists() and not path.exists():
            os.replace(previous, path)
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


@contextmanager
def atomic_path(path, force: bool = False, directory: bool = False):
    """Yield a temporary path beside ``path``; on success move it into place.

    On any error the temporary file (or folder) is removed and ``path`` is untouched;
    what a killed process left behind is cleaned up by the next write of the same name.
    """
    clean_stale(path)
    path = check_writable(path, force, directory)
    parent = path.parent
    prefix = f".{path.name}.{_TAG}-{os.getpid()}."
    umask = os.umask(0)
    os.umask(umask)
    if directory:
        tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
        os.chmod(tmp, 0o777 & ~umask)
    else:
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=parent)
        os.close(fd)
        tmp = Path(name)
        os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        if directory:
            if path.exists():
                old = Path(tempfile.mkdtemp(prefix=f"{prefix}old.", dir=parent))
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
