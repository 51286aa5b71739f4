"""The one place where crater_infer sets JAX's global configuration."""

import os
import sys
import tempfile
from pathlib import Path

MIN_COMPILE_SECONDS = 0.1  # a program is kept on disk if it took this long to compile
OFF = ("off", "false", "no", "0", "none", "")  # CRATER_INFER_JAX_CACHE values that disable it


def enable_x64() -> None:
    """Switch JAX to float64 (crater_infer computes in double precision): at once where
    JAX is imported already, else when it is (so that ``import crater_infer`` and the
    command line's ``--help`` need not import it)."""
    if "jax" in sys.modules:
        sys.modules["jax"].config.update("jax_enable_x64", True)
    else:
        os.environ["JAX_ENABLE_X64"] = "1"


def cache_folder(path=None) -> Path | None:
    """The compiled-program cache's folder: ``path``, else ``$CRATER_INFER_JAX_CACHE``, else
    ``~/.cache/crater_infer/jax``; None where it is turned off (``off``, ``false``, ``0``)."""
    value = path if path is not None else os.environ.get("CRATER_INFER_JAX_CACHE")
    if value is not None and str(value).strip().lower() in OFF:
        return None
    return Path(value) if value is not None else Path.home() / ".cache" / "crater_infer" / "jax"


def _usable(folder: Path) -> str | None:
    """None if ``folder`` (created if missing) can hold the cache, else why not."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
    except (OSError, RuntimeError) as err:  # RuntimeError: no home folder to expand
        return getattr(err, "strerror", None) or str(err)
    return None


_said: set[str] = set()
# [folder or None] once the cache was enabled or disabled in this process
_chosen: list[Path | None] = []


def disable_compilation_cache() -> None:
    """Compile afresh in this process (and write nothing to disk); the Python API's default
    is the cache, as the command line's."""
    import jax

    _chosen[:] = [None]
    jax.config.update("jax_compilation_cache_dir", None)


def default_compilation_cache() -> Path | None:
    """The cache the first fit of a process turns on by itself, unless
    :func:`enable_compilation_cache` or :func:`disable_compilation_cache` was called
    (``CRATER_INFER_JAX_CACHE=off`` turns it off)."""
    if not _chosen:
        enable_compilation_cache()
    return _chosen[0]


def enable_compilation_cache(path=None, quiet=False) -> Path | None:
    """Keep JAX's compiled programs on disk, so a repeated fit skips compilation.

    The folder is ``path``, else ``$CRATER_INFER_JAX_CACHE``, else
    ``~/.cache/crater_infer/jax``; ``CRATER_INFER_JAX_CACHE=off`` (or ``false``, ``0``)
    disables the cache. A folder that cannot be written (read-only, a file, no home)
    leaves the cache off, said in one line on standard error. A damaged entry is removed
    and compiled again, not warned about on every run. Returns the folder in use, or None.
    """
    import jax

    try:
        folder = cache_folder(path)
    except RuntimeError:  # Path.home() with no home to find
        folder = None
    _chosen[:] = [None]
    if folder is None:
        return None
    why = _usable(folder)
    if why is not None:
        if not quiet and str(folder) not in _said:
            _said.add(str(folder))
            print(
                f"crater-infer: the compiled-program cache {folder} cannot be used ({why}); "
                "running without it (set CRATER_INFER_JAX_CACHE to a writable folder, or off)",
                file=sys.stderr,
            )
        return None
    from .jax_internals import drop_damaged_cache_entries

    drop_damaged_cache_entries()
    jax.config.update("jax_compilation_cache_dir", str(folder))
    # the programs worth keeping: a fit's few large ones (seconds each to compile); the
    # small helpers (keys, Gaussian draws) compile in milliseconds and are not kept
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _chosen[:] = [folder]
    return folder


def quiet_progress_import() -> None:
    """Import ``tqdm.auto`` (NumPyro's progress bars, and ours) without its notice that a
    notebook lacks ipywidgets: the package draws no bar unless asked, and then a text one
    serves. Nothing else is silenced."""
    import contextlib
    import warnings

    with warnings.catch_warnings(), contextlib.suppress(ImportError):
        warnings.filterwarnings("ignore", message="IProgress not found")
        import tqdm.auto  # noqa: F401
