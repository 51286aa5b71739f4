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
import importlib
import json
import os
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

FORMAT = 2  # of the files in the store

MAGIC = b"crater-infer export 2\n"  # then the SHA-256 of the rest, then the rest
TRUSTED = ("crater_infer.", "numpyro.")  # whose NamedTuples a stored tree may name
# LLVM's optimisation level 1 in place of XLA's default 2: a cold fit of zhao2015-design
# compiles 5-10% less, to the same draws at the same warm speed (level 0 compiles a third
# less but samples 6 times slower); benchmarks.compile_options
COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}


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

    def __init__(self, fn, example, key=None, name="", before_export=None):
        self.name = name
        self.compile_s = None  # CPU seconds of this thread compiling (or loading) it
        self.loaded = False  # whether the export came from the store (not traced here)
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
        self.loaded = exported is not None
        if exported is None:
            if before_export is not None:  # what tracing ``fn`` needs done first
                before_export()
            exported = self._export(fn)
        self._lowered = jax.jit(exported.call).lower(*self.avals)
        self._future = _pool().submit(self._compile)

    def _compile(self):
        t = time.thread_time()
        try:
            return self._lowered.compile(compiler_options=COMPILER_OPTIONS)
        finally:
            self.compile_s = time.thread_time() - t

    def size(self) -> int:
        """The size of the lowered program (characters of its StableHLO text)."""
        return len(self._lowered.as_text())

    def _load(self):
        """The stored export, if a whole and sound one is there; None otherwise (a missing,
        truncated, foreign or damaged file is exported afresh, never trusted)."""
        if self.path is None:
            return None
        try:
            blob = self.path.read_bytes()
        except OSError:
            return None
        if not blob.startswith(MAGIC) or len(blob) < len(MAGIC) + 40:
            return None
        digest, body = blob[len(MAGIC) : len(MAGIC) + 32], blob[len(MAGIC) + 32 :]
        if hashlib.sha256(body).digest() != digest:
            return None
        try:
            n = int.from_bytes(body[:8], "little")
            self.out_tree = tree_from_json(json.loads(body[8 : 8 + n]))
            return jax.export.deserialize(bytearray(body[8 + n :]))
        except Exception:  # noqa: BLE001  (sound bytes of another layout: export afresh)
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
            tree = json.dumps(tree_to_json(self.out_tree)).encode()
            body = len(tree).to_bytes(8, "little") + tree + bytes(exported.serialize())
            blob = MAGIC + hashlib.sha256(body).digest() + body
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}")
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                tmp.write_bytes(blob)
                os.replace(tmp, self.path)  # atomic: a concurrent process sees all or nothing
            except OSError:  # a full or read-only store: this process keeps its export
                tmp.unlink(missing_ok=True)
        return exported

    def __call__(self, *args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        if tree != self.in_tree:  # type: ignore[operator]  # jaxlib's stub: no PyTreeDef.__ne__
            raise TypeError(f"arguments of structure {tree}, compiled for {self.in_tree}")
        # a campaign's data are on the device already (build_problem): passed as they are;
        # the rest (draws, points) copied over in one call, not one per array
        given = [
            x if isinstance(x, jax.Array) and x.dtype == a.dtype else None
            for x, a in zip(leaves, self.avals)
        ]
        copy = [i for i, x in enumerate(given) if x is None]
        moved = jax.device_put([np.asarray(leaves[i], self.avals[i].dtype) for i in copy])
        for i, x in zip(copy, moved):
            given[i] = x
        out = self._future.result()(*given)
        return jax.tree_util.tree_unflatten(self.out_tree, out)

    def out_shapes(self):
        """The outputs' shapes and dtypes (``jax.ShapeDtypeStruct``), without running."""
        return jax.tree_util.tree_unflatten(self.out_tree, self._lowered.out_info)


def signature(args) -> tuple:
    """What a Program is compiled for: the arguments' structure, shapes and dtypes."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    return (str(tree), _avals(leaves))


def tree_to_json(treedef):
    """A pytree structure as JSON: lists, tuples, dicts, None and NamedTuples (by name).

    What the store keeps instead of a pickle: reading it back builds containers and
    NamedTuples of trusted modules only, and runs no other code.
    """

    def encode(node):
        if isinstance(node, int):  # a leaf's index
            return node
        if node is None:
            return {"none": 1}
        if isinstance(node, tuple) and hasattr(node, "_fields"):
            cls = type(node)
            return {"nt": f"{cls.__module__}:{cls.__qualname__}", "of": [encode(v) for v in node]}
        if isinstance(node, (tuple, list)):
            return {"tuple" if isinstance(node, tuple) else "list": [encode(v) for v in node]}
        if isinstance(node, dict):  # keys: strings, or tuples of strings (("ll", "Dc"))
            return {
                "dict": [
                    [list(k) if isinstance(k, tuple) else k, encode(v)] for k, v in node.items()
                ]
            }
        raise TypeError(f"cannot store a pytree node of type {type(node).__name__}")

    skeleton = jax.tree_util.tree_unflatten(treedef, list(range(treedef.num_leaves)))
    return encode(skeleton)


def tree_from_json(data):
    """The pytree structure :func:`tree_to_json` wrote."""

    def decode(node):
        if isinstance(node, int):
            return node
        if "none" in node:
            return None
        if "nt" in node:
            module, _, name = node["nt"].partition(":")
            if not module.startswith(TRUSTED):
                raise ValueError(f"untrusted type {node['nt']}")
            cls: Any = importlib.import_module(module)
            for part in name.split("."):
                cls = getattr(cls, part)
            return cls(*(decode(v) for v in node["of"]))
        if "tuple" in node:
            return tuple(decode(v) for v in node["tuple"])
        if "list" in node:
            return [decode(v) for v in node["list"]]
        return {tuple(k) if isinstance(k, list) else k: decode(v) for k, v in node["dict"]}

    return jax.tree_util.tree_structure(decode(data))
