"""Numba's cache is keyed by the kernels' source (uvms._jit_cache): no stale code after an edit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from uvms import _jit_cache

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    (root / "sim").mkdir(parents=True)
    (root / "sim" / "loop.py").write_text("import numba\n\n@numba.njit(cache=True)\ndef f(x):\n"
                                          "    return g(x)\n")  # fmt: skip
    (root / "kern.py").write_text("from numba import njit\n\n@njit\ndef g(x):\n    return x\n")
    (root / "cli.py").write_text("def main():\n    return 0\n")
    return root


def test_an_edit_to_any_kernel_file_changes_the_key(tmp_path):
    root = _tree(tmp_path)
    k0 = _jit_cache.source_key(root)
    assert k0 == _jit_cache.source_key(root) and len(k0) == 16
    # the callee's file, not the cached caller's: what numba's own stamp misses
    (root / "kern.py").write_text("from numba import njit\n\n@njit\ndef g(x):\n    return 2 * x\n")
    k1 = _jit_cache.source_key(root)
    assert k1 != k0
    (root / "cli.py").write_text("def main():\n    return 1\n")  # no numba: same cache
    assert _jit_cache.source_key(root) == k1


def test_the_directory_sits_under_the_users_numba_cache_dir_once(tmp_path):
    root = _tree(tmp_path)
    key = _jit_cache.PREFIX + _jit_cache.source_key(root)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "c"), "HOME": str(tmp_path)}
    d = _jit_cache.cache_dir(env, root)
    assert d == str(tmp_path / "c" / key)
    assert _jit_cache.cache_dir({**env, "NUMBA_CACHE_DIR": d}, root) == d  # a child: not nested
    home = _jit_cache.cache_dir({"HOME": str(tmp_path)}, root)
    assert Path(home).parent.parts[-2:] == ("uvms", "numba") and Path(home).name == key


def test_the_compiled_loop_caches_into_the_keyed_directory(tmp_path):
    code = (
        "import json, os, uvms, numba\n"
        "from uvms.runs.run import kernel_cache_dir\n"
        "print(json.dumps([os.environ['NUMBA_CACHE_DIR'], numba.config.CACHE_DIR,"
        " kernel_cache_dir()]))\n"
    )
    env = dict(os.environ, PYTHONPATH=SRC, NUMBA_CACHE_DIR=str(tmp_path / "nc"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    environ, config_dir, loop_dir = json.loads(out.strip().splitlines()[-1])
    key = _jit_cache.PREFIX + _jit_cache.source_key()
    assert environ == config_dir == str(tmp_path / "nc" / key)
    assert loop_dir is not None and Path(loop_dir).is_relative_to(config_dir)
