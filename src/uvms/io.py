"""Crash-safe result files: write to a temporary name, then rename."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _tmp_in(path: Path, suffix: str) -> Path:
    """A temporary file beside ``path``, with the permissions a plain open() would give."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files
    return Path(tmp)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a crash never leaves a partial file."""
    path = Path(path)
    tmp = _tmp_in(path, ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def atomic_write_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, default=_jsonable, allow_nan=True) + "\n")


def atomic_savez(path: Path, *, level: int | None = None, **arrays) -> None:
    """An ``.npz`` of ``arrays`` (deflated, as ``np.savez_compressed``), atomically.

    ``level``: zlib compression level 1–9 (None: zlib's default, 6, as numpy's);
    0 stores the arrays uncompressed. ``np.load`` reads every level alike.
    """
    import zipfile

    path = Path(path)
    tmp = _tmp_in(path, ".npz")
    method = zipfile.ZIP_STORED if level == 0 else zipfile.ZIP_DEFLATED
    try:
        with open(tmp, "wb") as fh, zipfile.ZipFile(fh, "w", compression=method,
                                                    compresslevel=level or None) as zf:  # fmt: skip
            for key, value in arrays.items():
                with zf.open(f"{key}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_with(path: Path, write) -> None:
    """Call ``write(tmp)`` on a temporary name beside ``path``, then rename it to ``path``."""
    path = Path(path)
    tmp = _tmp_in(path, path.suffix)
    try:
        write(str(tmp))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_savefig(fig, path: Path, **kw) -> None:
    path = Path(path)
    tmp = _tmp_in(path, path.suffix)
    try:
        fig.savefig(tmp, **kw)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def git_revision() -> str | None:
    """The git revision of the source tree, if it is a checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


#: the largest input file (scenario, sweep, model, URDF) uvms reads, bytes
MAX_INPUT_BYTES = 50 * 1024 * 1024


def read_input_text(path, what: str, *, limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of an input file, checked before it is read.

    Refuses, with :class:`uvms.errors.ConfigError` naming ``what`` and the path,
    anything that is not a regular file (a directory, ``/dev/zero``, a FIFO that
    would block), a file over ``limit`` bytes, and text that is not UTF-8.
    """
    import stat

    from .errors import ConfigError

    p = Path(path)
    try:
        st = os.stat(p)  # never blocks, even on a FIFO
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r}: cannot read it ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)"
                if stat.S_ISFIFO(st.st_mode) else "a device or socket")  # fmt: skip
        raise ConfigError(f"{what} {str(p)!r} is {kind}, not a regular file; give a file path")
    if st.st_size > limit:
        raise ConfigError(
            f"{what} {str(p)!r} is {st.st_size / 2**20:.0f} MiB, over the {limit / 2**20:.0f} "
            "MiB uvms reads; give the right file"
        )
    try:
        with open(p, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r}: cannot read it ({exc.strerror})") from None
    if len(data) > limit:
        raise ConfigError(f"{what} {str(p)!r} is over the {limit / 2**20:.0f} MiB uvms reads")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {str(p)!r} is not UTF-8 text (byte {exc.start}: "
            f"{data[exc.start : exc.start + 1]!r}); save it as UTF-8"
        ) from None
