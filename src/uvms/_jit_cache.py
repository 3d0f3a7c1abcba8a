"""Numba's on-disk cache, in a directory keyed by the source of every compiled kernel.

Numba keys a cached function on its own file's time stamp only. The compiled
closed loop (``sim/compiled.py``) calls kernels in a dozen other files
(``model/kernels.py``, the laws in ``control/``, the pool stages, ...), so an
edit to one of those left the loop's cached machine code in use: a source
checkout, a ``git pull`` or a user's own change to a kernel then ran the old
code without a word (seen here: a BlueROV2 run 1e-9 off after a kernel edit).

:func:`configure` (called by ``uvms/__init__.py`` before any kernel module is
imported) points numba at ``BASE/uvms-KEY``, where KEY hashes the text of
every module of the package that mentions numba, so any change to any kernel
gives a fresh cache directory and a full, correct compile. BASE is
``NUMBA_CACHE_DIR`` if the user set it, else ``$XDG_CACHE_HOME/uvms/numba``
(``~/.cache/uvms/numba``). Where BASE cannot be written, numba falls back to
its own locations (``__pycache__`` beside the sources, or its user-wide
directory).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
#: the prefix of the keyed directory's name
PREFIX = "uvms-"


def source_key(root: Path = PACKAGE) -> str:
    """16 hex digits of sha256 over the path and text of every ``*.py`` under ``root``
    that mentions numba (the kernel modules and those they call)."""
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        data = f.read_bytes()
        if b"numba" in data:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(data)
            h.update(b"\0")
    return h.hexdigest()[:16]


def cache_dir(environ=os.environ, root: Path = PACKAGE) -> str:
    """The keyed cache directory for this source (see the module docstring)."""
    key = PREFIX + source_key(root)
    base = environ.get("NUMBA_CACHE_DIR")
    if base and os.path.basename(os.path.normpath(base)) == key:
        return base  # a child process of ours: already keyed
    if not base:
        xdg = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(xdg, "uvms", "numba")
    return os.path.join(base, key)


def configure() -> str:
    """Point numba's cache at :func:`cache_dir` (environment for numba and child
    processes; numba's config too if numba is already imported). Returns the path."""
    path = cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = path
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = path
    return path
