"""Compiled-program caches that cannot be written, or are damaged: a one-line fallback,
a repair, never a warning; reading units writes and unpickles no cache."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

# caches that cannot be written, or are damaged

SMALL_JIT = (
    "import jax, jax.numpy as jnp, crater_infer as ci, crater_infer.base.config as c;"
    "c.enable_x64(); print(c.enable_compilation_cache());"
    # a program this small is not kept by default (under MIN_COMPILE_SECONDS): keep it here
    "jax.config.update('jax_persistent_cache_min_compile_time_secs', 0);"
    "print(float(jax.jit(lambda x: jnp.sin(x) * 2)(1.0)))"
)


def _python(code, env):
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cache_locations_that_cannot_be_used_fall_back_in_one_line(tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder")
    run = _python(SMALL_JIT, {"CRATER_INFER_JAX_CACHE": str(a_file)})
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["None", str(2 * np.sin(1.0))]
    assert run.stderr.count("cannot be used") == 1 and "Traceback" not in run.stderr
    for off in ("off", "OFF", "false", "0"):
        run = _python(SMALL_JIT, {"CRATER_INFER_JAX_CACHE": off})
        assert run.returncode == 0 and run.stdout.split()[0] == "None", run.stderr
        assert not Path(off).exists()


def test_a_damaged_cache_is_repaired_not_warned_about(tmp_path):
    env = {"CRATER_INFER_JAX_CACHE": str(tmp_path / "jax"), "HOME": str(tmp_path)}
    assert _python(SMALL_JIT, env).returncode == 0
    entries = [p for p in (tmp_path / "jax").iterdir() if p.name.endswith("-cache")]
    assert entries
    for p in entries:  # every entry truncated to half its size
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    for _ in range(2):
        run = _python(SMALL_JIT, env)
        assert run.returncode == 0 and "Error reading" not in run.stderr, run.stderr
        assert run.stdout.split()[1] == str(2 * np.sin(1.0))
    sizes = [p.stat().st_size for p in entries]
    assert all(s > 0 for s in sizes)


def test_reading_units_writes_and_unpickles_no_cache(tmp_path):
    env = {
        "HOME": str(tmp_path),
        "XDG_CACHE_HOME": str(tmp_path / ".cache"),
        "CRATER_INFER_JAX_CACHE": "off",
    }
    code = (
        "from crater_infer.campaign.units import parse_quantity as q;"
        "print(q('3.1mm', 'length', 'D'))"
    )
    run = _python(code, env)
    assert run.returncode == 0 and run.stdout.strip() == "0.0031", run.stderr
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]  # pint's pickles: none
