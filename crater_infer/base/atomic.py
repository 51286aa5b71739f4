"""Atomic writes: a result appears whole or not at all, and never replaces one silently."""

import glob
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError, ResultKept

MANIFEST = ".crater-infer"  # in every results folder: what crater-infer wrote there
GENERATOR = "crater_infer"  # named at the top of the text files it writes (report, plan)
# the first lines of the tables it writes, by kind: a user's file that merely names the
# package (a README beginning "# crater_infer", a script importing it) is never one
TABLE_HEADS = {
    "plan": re.compile(rb"# crater_infer design plan: goal \S"),
    "predictions": re.compile(rb"# crater_infer \d[\w.+-]*: the plan .+ with the predictions of "),
}


KINDS = {"fit": "a fit", "report": "a report", "table": "a table", "folder": "a results folder"}


def check_writable(
    path, force: bool = False, directory: bool = False, inputs=(), kind: str | None = None
) -> Path:
    """``path`` as a Path, if a result can be written there (checked before any work).

    An :class:`InputError` if it exists and ``force`` is not set; if its folder is missing
    or cannot be written; or if its name is too long. ``force`` replaces only what
    crater-infer wrote (a fit file, a report, a plan, a results folder holding nothing
    else), never one of ``inputs`` (the paths the command reads) or a folder holding
    one, the working directory, a folder where a file goes (or the reverse), anything
    that is not a regular file or folder, or a result of another ``kind`` (a fit by a
    table: see :data:`KINDS`).
    """
    path = Path(path)
    if os.path.lexists(path):
        if not force:
            raise InputError(f"{path} exists; choose another name or pass --force to replace it")
        found = _check_replaceable(path, directory, inputs)
        if kind is not None and found != kind:
            raise InputError(
                f"{path} is {KINDS[found]} crater-infer wrote; --force replaces it only with "
                f"another {KINDS[found].split()[-1]}, not {KINDS[kind]}: choose another name"
            )
    if not path.parent.is_dir():
        raise InputError(f"{path.parent} does not exist; create the folder first")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise InputError(f"{path.parent} cannot be written; choose a folder you can write to")
    try:
        limit = os.pathconf(path.parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(path.name.encode()) > limit:
        raise InputError(
            f"{path.name[:40]}...: the name is {len(path.name.encode())} bytes, more than "
            f"the {limit} this file system allows; choose a shorter name"
        )
    return path


def _check_replaceable(path: Path, directory: bool, inputs) -> str:
    """Refuse ``--force`` over anything crater-infer did not write (see check_writable);
    the kind of result it is (a key of :data:`KINDS`)."""
    wanted = "a folder" if directory else "a file"
    if path.is_symlink() or not (path.is_file() or path.is_dir()):
        raise InputError(
            f"{path} is not a regular {'folder' if directory else 'file'} (a link, device, "
            f"pipe or socket); --force replaces only {wanted} of crater-infer's results: "
            "choose another name"
        )
    if path.is_dir() != directory:
        what = "a folder" if path.is_dir() else "a file"
        raise InputError(
            f"{path} is {what}; --force replaces only {wanted} of results: choose another name"
        )
    real = path.resolve()
    if real == Path.cwd().resolve() or real in Path.cwd().resolve().parents:
        raise InputError(f"{path} is the working directory or holds it; choose another name")
    for given in inputs:
        if given is None:
            continue
        g = Path(given).resolve()
        if g == real or real in g.parents:
            raise InputError(
                f"{path} {'is' if g == real else 'holds'} an input of this command ({given}); "
                "--force never replaces inputs: choose another name"
            )
    found = written_kind(path)
    if found is None:
        raise InputError(
            f"{path} was not written by crater-infer (or holds other files too); --force "
            "replaces only crater-infer's own results: choose another name or move it"
        )
    return found


def written_here(path: Path) -> bool:
    """Whether ``path`` is a result crater-infer wrote (see :func:`written_kind`)."""
    return written_kind(path) is not None


def written_kind(path: Path) -> str | None:
    """Which of crater-infer's results ``path`` is (a key of :data:`KINDS`), or None: a
    folder whose manifest lists every file in it, a fit (NetCDF with crater-infer's
    provenance), a report, or a table (a plan or predictions) whose first line is the one
    the package writes for its kind (:data:`TABLE_HEADS`)."""
    path = Path(path)
    if path.is_dir():
        try:
            listed = set(json.loads((path / MANIFEST).read_text())["files"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return "folder" if _entries(path) - {MANIFEST} <= listed else None
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    if head.startswith(b"\x89HDF\r\n\x1a\n"):
        try:
            import netCDF4

            with netCDF4.Dataset(path) as nc:
                return "fit" if "crater_infer_version" in nc.ncattrs() else None
        except (OSError, RuntimeError, ValueError):
            return None
    if head.startswith(b"<!DOCTYPE html>"):  # a report (its generator, or an older title)
        marks = (f'name="generator" content="{GENERATOR}'.encode(), b"<title>crater_infer")
        return "report" if any(mark in head for mark in marks) else None
    first = head.split(b"\n", 1)[0]
    return "table" if any(h.match(first) for h in TABLE_HEADS.values()) else None


_TAG = "crater-infer"  # temporary names: .NAME.crater-infer-PID.XXXX[.tmp], .old. for swaps


def _short(name: str) -> str:
    """``name``, or for a long one a prefix and a digest: temporary names must fit."""
    if len(name.encode()) <= 120:
        return name
    digest = hashlib.sha1(name.encode()).hexdigest()[:12]
    return name.encode()[:80].decode(errors="ignore") + "-" + digest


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
    name = _short(path.name)
    pattern = re.compile(rf"\.{re.escape(name)}\.{_TAG}-(\d+)\.(old\.)?")
    stale = []
    try:
        found = list(path.parent.glob(f".{glob.escape(name)}.{_TAG}-*"))
    except OSError:
        return
    for p in found:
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


def _entries(folder: Path) -> set:
    """Every file and link under ``folder`` (relative names); links, to files or to
    folders, are entries of their own and never followed."""
    out = set()
    for root, dirs, files in os.walk(folder, followlinks=False):
        here = Path(root).relative_to(folder)
        links = [d for d in dirs if os.path.islink(os.path.join(root, d))]
        out |= {str(here / name) for name in (*files, *links)}
    return out


def _manifest(folder: Path) -> None:
    files = sorted(_entries(folder))
    (folder / MANIFEST).write_text(
        json.dumps({"written_by": GENERATOR, "files": files}, indent=1) + "\n"
    )


def _move_in(tmp: Path, path: Path, directory: bool) -> None:
    """Move a finished result into place without replacing what appeared meanwhile.

    A file is linked under its name (which fails where a file exists) and then unlinked
    from its temporary name; a folder is renamed, which fails over a folder holding
    anything (every results folder holds its manifest). Where something appeared, the
    result is kept beside it under another name, which the error says.
    """
    try:
        if directory:
            os.rename(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except (PermissionError, NotImplementedError) as err:  # no hard links here
                if path.exists():
                    raise FileExistsError(str(path)) from err
                os.rename(tmp, path)
            else:
                tmp.unlink()
        return
    except OSError as err:  # FileExistsError, or a folder over a folder that holds files
        if not os.path.lexists(path) and not isinstance(err, FileExistsError):
            raise
    kept = path.with_name(f"{_short(path.stem)}.{os.getpid()}{path.suffix}")
    os.rename(tmp, kept)
    raise ResultKept(
        f"{path} appeared while this run worked (another run wrote it); this run's result "
        f"is kept as {kept}",
        kept,
    )


@contextmanager
def atomic_path(path, force: bool = False, directory: bool = False, inputs=(), kind=None):
    """Yield a temporary path beside ``path``; on success move it into place.

    On any error the temporary file (or folder) is removed and ``path`` is untouched;
    what a killed process left behind is cleaned up by the next write of the same name.
    Without ``force``, a result that another run put at ``path`` meanwhile is never
    replaced (this one is kept under another name, and an :class:`InputError` says so).
    A folder gets a manifest of what was written, which is what lets ``force`` replace it.
    """
    clean_stale(path)
    path = check_writable(path, force, directory, inputs, kind)
    parent = path.parent
    prefix = f".{_short(path.name)}.{_TAG}-{os.getpid()}."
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
            _manifest(tmp)
        if force and os.path.lexists(path):
            check_writable(path, force, directory, inputs, kind)  # still ours, still allowed
            if directory:
                old = Path(tempfile.mkdtemp(prefix=f"{prefix}old.", dir=parent))
                os.replace(path, old / path.name)
                os.replace(tmp, path)
                shutil.rmtree(old)
            else:
                os.replace(tmp, path)
        else:
            _move_in(tmp, path, directory)
    except BaseException:
        if directory:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise


def rescue_folder() -> Path:
    """Where a result is kept when it cannot be written where asked: ``$CRATER_INFER_RESCUE``,
    else the system's temporary folder (the first of :func:`rescue_folders`)."""
    return rescue_folders()[0]


def rescue_folders(path=None) -> list[Path]:
    """Where a result that cannot be written at ``path`` may be kept, in turn:
    ``$CRATER_INFER_RESCUE``, the system's temporary folder (where one can be found), the
    working directory and the folder above ``path``'s."""
    out = []
    if os.environ.get("CRATER_INFER_RESCUE"):
        out.append(Path(os.environ["CRATER_INFER_RESCUE"]))
    try:
        out.append(Path(tempfile.gettempdir()))
    except OSError:  # no usable temporary folder (a full disk)
        pass
    out.append(Path.cwd())
    if path is not None:
        out.append(Path(os.path.abspath(path)).parent.parent)
    return list(dict.fromkeys(out))


def write_result(path, write, *, force=False, directory=False, inputs=(), kind=None) -> Path:
    """``write(tmp)`` a result to ``path`` atomically, and keep it where that fails.

    A result that took minutes is never lost: if ``path`` exists (the command checked it
    was free before the work, so another run took it meanwhile), the result is written
    beside it under another name, which the error says; if writing it at ``path`` fails
    (no space, a quota, a file system error, its folder removed during the work), it is
    written into the first of :func:`rescue_folders` that takes it, and the
    :class:`InputError` says where (or, where none does, that nothing was saved).
    """
    if not force and os.path.lexists(path):  # checked free before the work: taken meanwhile
        kept = Path(path).with_name(f"{_short(Path(path).stem)}.{os.getpid()}{Path(path).suffix}")
        if not os.path.lexists(kept):
            with atomic_path(kept, directory=directory) as tmp:
                write(tmp)
            raise ResultKept(
                f"{path} exists (another run wrote it while this one worked); this run's "
                f"result is kept as {kept}",
                kept,
            )
    try:
        with atomic_path(path, force, directory, inputs, kind) as tmp:
            write(tmp)
        return Path(path)
    except OSError as err:
        reason = err.strerror or str(err)
    except InputError as err:  # refused at saving, after the work (its folder removed
        reason = str(err)  # meanwhile, say): a write that failed, the result kept
    except RuntimeError as err:  # the NetCDF/HDF5 library's own write error (a full disk)
        if not _storage_error(err):
            raise
        reason = str(err)
    tried = []
    for rescue in rescue_folders(path):
        kept = rescue / f"crater-infer-{os.getpid()}-{_short(Path(path).name)}"
        try:
            with atomic_path(kept, directory=directory) as tmp:
                write(tmp)
        except (OSError, InputError, RuntimeError) as err2:
            if isinstance(err2, RuntimeError) and not _storage_error(err2):
                raise
            tried.append(f"{rescue} ({getattr(err2, 'strerror', None) or err2})")
            continue
        raise ResultKept(
            f"{path} could not be written ({reason}); the result was saved as {kept}", kept
        )
    raise InputError(
        f"{path} could not be written ({reason}), nor a copy in {'; '.join(tried)}; nothing "
        "was saved: free some space (or set CRATER_INFER_RESCUE to a writable folder) and "
        "run again"
    )


def _storage_error(err: RuntimeError) -> bool:
    """Whether a RuntimeError is the NetCDF or HDF5 library failing to write."""
    return str(err).startswith(("NetCDF:", "HDF"))


def jsonable(x):
    """NaN and inf as null, so the output is strict JSON; a record as its ``to_dict()``, or
    with a ``to_json()`` as what that returns."""
    if isinstance(x, Mapping):
        return {k: jsonable(v) for k, v in x.items()}
    if hasattr(x, "to_dict"):  # a record (a comparison row, a fit's diagnostics)
        return jsonable(x.to_dict())
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, "to_json"):  # a record that writes as a plain value (a fit's finding)
        return jsonable(x.to_json())
    return x
