"""Programs compiled ahead: traced once ever, compiled in parallel, kept across processes.

A fit runs a handful of large programs (the Newton step, the NUTS kernels, the predictive
draws). Left to ``jax.jit``, each is traced, lowered and compiled when first called, one
after another, in every process; the persistent compilation cache spares only XLA's part.
A :class:`Program` instead

- exports the function (``jax.export``: traced and lowered to StableHLO once) and keeps
  the serialized export beside the compilation cache, so a later process deserializes it
  instead of tracing the model again;
- compiles it in a background thread as soon as its argument shapes are known, so the
  programs of a fit compile side by side (XLA releases the GIL) while the main thread
  finds the mode.

Exports are keyed by everything that decides the program: its name and argument shapes,
the model's structure (law, observables, options, priors), the package's source and the
JAX version; user laws (whose code the key cannot see) are exported afresh per process.
"""

import concurrent.futures
import functools
import hashlib
import os
import pickle
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

FORMAT = 1  # of the files in the store


@functools.cache
def _pool():
    workers = max(2, os.cpu_count() or 2)
    return concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="crater-compile")


@functools.cache
def source_hash() -> str:
    """A hash of the package's source: an edited package never loads a stale export."""
    h = hashlib.sha256(jax.__version__.encode())
    root = Path(__file__).resolve().parents[1]
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def store_folder() -> Path | None:
    """Where exports are kept: beside JAX's persistent cache, if one is enabled."""
    cache = jax.config.jax_compilation_cache_dir
    return Path(cache) / "crater_infer_exports" if cache else None


def _avals(leaves):
    """Shapes and dtypes of arrays, numbers or ``ShapeDtypeStruct``s (never weakly typed)."""
    return tuple(
        jax.ShapeDtypeStruct(x.shape, x.dtype)
        if isinstance(x, jax.ShapeDtypeStruct)
        else jax.ShapeDtypeStruct(np.shape(x), jnp.result_type(x))
        for x in leaves
    )


class Program:
    """``fn`` compiled for the argument shapes of ``example``; call it as ``fn``.

    ``key`` (a string naming the model structure and the program) enables the store
    across processes; without it the program is exported for this process only.
    """

    def __init__(self, fn, example, key=None):
        leaves, self.in_tree = jax.tree_util.tree_flatten(example)
        self.avals = _avals(leaves)
        self.path = None
        folder = store_folder()
        if key is not None and folder is not None:
            digest = hashlib.sha256(
                f"{FORMAT}|{key}|{self.in_tree}|{self.avals}|{source_hash()}".encode()
            ).hexdigest()
            self.path = folder / f"{digest}.bin"
        exported = self._load()
        if exported is None:
            exported = self._export(fn)
        self._lowered = jax.jit(exported.call).lower(*self.avals)
        self._future = _pool().submit(self._lowered.compile)

    def _load(self):
        if self.path is None or not self.path.exists():
            return None
        try:
            blob = pickle.loads(self.path.read_bytes())
            self.out_tree = blob["out_tree"]
            return jax.export.deserialize(blob["exported"])
        except Exception:  # noqa: BLE001  (a damaged or foreign file: export afresh)
            return None

    def _export(self, fn):
        box = {}

        def flat(*leaves):
            out = fn(*jax.tree_util.tree_unflatten(self.in_tree, leaves))
            out_leaves, box["tree"] = jax.tree_util.tree_flatten(out)
            return out_leaves

        exported = jax.export.export(jax.jit(flat))(*self.avals)
        self.out_tree = box["tree"]
        if self.path is not None:
            blob = {"out_tree": self.out_tree, "exported": exported.serialize()}
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}")
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                tmp.write_bytes(pickle.dumps(blob))
                os.replace(tmp, self.path)  # atomic: a concurrent process sees all or nothing
            except OSError:  # a full or read-only store: this process keeps its export
                tmp.unlink(missing_ok=True)
        return exported

    def __call__(self, *args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        if tree != self.in_tree:
            raise TypeError(f"arguments of structure {tree}, compiled for {self.in_tree}")
        leaves = [jnp.asarray(x, a.dtype) for x, a in zip(leaves, self.avals)]
        out = self._future.result()(*leaves)
        return jax.tree_util.tree_unflatten(self.out_tree, out)

    def out_shapes(self):
        """The outputs' shapes and dtypes (``jax.ShapeDtypeStruct``), without running."""
        return jax.tree_util.tree_unflatten(self.out_tree, self._lowered.out_info)


def signature(args) -> tuple:
    """What a Program is compiled for: the arguments' structure, shapes and dtypes."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    return (str(tree), _avals(leaves))
