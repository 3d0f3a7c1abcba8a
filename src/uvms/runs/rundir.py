"""Run directories that never mix or lose results.

Every verb that writes results (``run``, ``compare``, ``stability``) opens its
output directory through :class:`RunDir`:

* a directory that is not empty is refused unless ``overwrite=True``, which
  clears it first (only if it is a uvms run directory, i.e. has a
  ``manifest.json``: ``--overwrite`` never empties an arbitrary folder);
* a lock file (``.uvms.lock``, an exclusive ``flock``) refuses a second run
  into the same directory while the first is running; the kernel drops the
  lock if a run dies, so a stale lock never blocks;
* ``manifest.json`` is written first with status ``running`` and rewritten at
  the end as ``complete``, ``failed`` or ``interrupted``, with the message and
  every file of the directory with its size in bytes and sha256;
* with ``resume=True`` (``uvms tune``) an unfinished directory of the same kind
  and the same ``arguments`` is reopened with its files kept, so the verb can
  skip what is already on disk; other arguments are refused, naming them.

Used as a context manager, any exception leaves the manifest ``failed`` (with
the exception's message) and a Ctrl-C leaves it ``interrupted``; the
exception propagates. Every file is written atomically (:mod:`uvms.io`).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import hashlib
import json
import os
import platform
import shutil
import signal
import threading
from pathlib import Path

from ..errors import ConfigError
from ..io import atomic_write_json

# fcntl is imported where the lock is taken (POSIX only; reading a run dir needs no lock).

MANIFEST = "manifest.json"
LOCK = ".uvms.lock"
STATUSES = ("running", "complete", "failed", "interrupted")


class RunDirError(ConfigError):
    """The output directory cannot be used (not empty, a file, locked, not writable)."""


def default_dir(prefix: str) -> Path:
    """``runs/PREFIX-YYYYmmdd-HHMMSS``, with ``-2``, ``-3``, ... if that exists already."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{prefix}-{stamp}"
    path, i = base, 1
    while path.exists():
        i += 1
        path = base.with_name(f"{base.name}-{i}")
    return path


def sha256(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _reason(exc: OSError) -> str:
    return exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))


def _check_path(out: Path, flag: str) -> None:
    """Refuse, with one message, a path that is a file or lies under a file."""
    if out.exists() and not out.is_dir():
        raise RunDirError(
            f"{flag} {str(out)!r} is a file, not a directory; choose a directory path"
        )
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise RunDirError(
                    f"{flag} {str(out)!r}: {str(parent)!r} is a file, so nothing can be "
                    "created under it; choose another directory"
                )
            break


class RunDir:
    """An output directory with a lock and a manifest (see the module docstring).

    Parameters
    ----------
    path : the directory; created (with parents) if missing.
    overwrite : clear a non-empty run directory instead of refusing it.
    meta : what the manifest says about the run (scenario, seeds, ...);
        :meth:`update` adds to it.
    flag : how the user named the directory, for messages (``--out``).
    resume : reopen an unfinished run directory of the same ``meta["kind"]`` and
        ``meta["arguments"]`` with its files kept (:attr:`resumed` is then True).
    """

    def __init__(
        self,
        path,
        *,
        overwrite: bool = False,
        meta: dict | None = None,
        flag: str = "--out",
        resume: bool = False,
    ):
        self.path = Path(path)
        self.overwrite = bool(overwrite)
        self.resume = bool(resume)
        self.resumed = False
        self.meta = dict(meta or {})
        self.flag = flag
        self.status = "new"
        self._lock_fh = None

    # --- opening ---------------------------------------------------------

    def open(self) -> RunDir:
        """Create and lock the directory, refuse it if not empty, write ``running``."""
        out, flag = self.path, self.flag
        _check_path(out, flag)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunDirError(
                f"{flag} {str(out)!r}: cannot create the directory ({_reason(exc)}); "
                "choose a writable location"
            ) from None
        self._lock()
        try:
            others = sorted(p.name for p in out.iterdir() if p.name != LOCK)
            if others and self.resume and not self.overwrite and self._resumable():
                self.resumed = True
            elif others:
                if not self.overwrite:
                    shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
                    raise RunDirError(
                        f"{flag} {str(out)!r} is not empty ({len(others)} entries: {shown}); "
                        "pass --overwrite to replace its contents, or choose a new directory"
                    )
                if MANIFEST not in others:
                    raise RunDirError(
                        f"{flag} {str(out)!r} is not empty and is not a uvms run directory "
                        f"(no {MANIFEST}); --overwrite only clears run directories: choose "
                        "a new or empty directory, or delete this one yourself"
                    )
                self._clear(others)
            self.write_manifest("running")
        except BaseException:
            self._unlock()
            raise
        return self

    def _resumable(self) -> bool:
        """True if the directory holds an unfinished run of the same kind and arguments."""
        old = self.manifest()
        kind = self.meta.get("kind")
        if not old or old.get("kind") != kind or old.get("status") == "complete":
            return False
        then, now = old.get("arguments", {}), self.meta.get("arguments", {})
        changed = sorted(k for k in then.keys() | now.keys() if then.get(k) != now.get(k))
        if changed:
            diff = ", ".join(f"{k}: {then.get(k)!r} then, {now.get(k)!r} now" for k in changed)
            raise RunDirError(
                f"{self.flag} {str(self.path)!r} holds an unfinished `uvms {kind}` with other "
                f"options ({diff}); rerun with the same options to resume it, pass "
                "--overwrite to start again, or choose a new directory"
            )
        return True

    def _lock(self) -> None:
        import fcntl

        lock = self.path / LOCK
        try:
            fh = open(lock, "a+")  # noqa: SIM115 (held open for the run)
        except OSError as exc:
            raise RunDirError(
                f"{self.flag} {str(self.path)!r}: cannot write there ({_reason(exc)}); "
                "choose a writable directory"
            ) from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise RunDirError(
                f"{self.flag} {str(self.path)!r} is in use by another uvms run ({holder}, "
                f"lock file {LOCK}); wait for it to finish or choose another directory"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {platform.node()}\n")
        fh.flush()
        self._lock_fh = fh

    def _unlock(self) -> None:
        if self._lock_fh is not None:
            with contextlib.suppress(OSError):
                (self.path / LOCK).unlink()
            self._lock_fh.close()  # closing releases the flock
            self._lock_fh = None

    def _clear(self, names: list[str]) -> None:
        for name in names:
            p = self.path / name
            try:
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            except OSError as exc:
                raise RunDirError(
                    f"--overwrite: cannot remove {str(p)!r} ({_reason(exc)})"
                ) from None

    def lock_existing(self) -> None:
        """Lock an existing run directory (to add an export); refused while a run writes it."""
        self._lock()

    def release(self) -> None:
        self._unlock()

    # --- the manifest ----------------------------------------------------

    def manifest(self) -> dict:
        """The directory's manifest (empty if it has none or it is unreadable)."""
        try:
            return json.loads((self.path / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}

    def record_export(self, name: str) -> None:
        """List a file added after the run under ``exports`` in the manifest."""
        data = self.manifest()
        if not data:
            return
        p = self.path / name
        entry = {"name": name, "bytes": p.stat().st_size, "sha256": sha256(p),
                 "written": _dt.datetime.now().isoformat(timespec="seconds")}  # fmt: skip
        data["exports"] = [e for e in data.get("exports", []) if e.get("name") != name] + [entry]
        atomic_write_json(self.path / MANIFEST, data)

    def update(self, **meta) -> None:
        """Add entries to what the manifest says (written at the next status change)."""
        self.meta.update(meta)

    def files(self) -> list[dict]:
        """Every file of the directory (but the manifest and lock): name, bytes, sha256."""
        out = []
        for p in sorted(self.path.rglob("*")):
            rel = p.relative_to(self.path).as_posix()
            if not p.is_file() or rel in (MANIFEST, LOCK) or p.name.startswith("."):
                continue
            out.append({"name": rel, "bytes": p.stat().st_size, "sha256": sha256(p)})
        return out

    def write_manifest(self, status: str, message: str | None = None) -> None:
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        self.status = status
        data = {"status": status}
        if message is not None:
            self.meta["message"] = message
        data.update(self.meta)
        data["written"] = _dt.datetime.now().isoformat(timespec="seconds")
        data["files"] = self.files()
        atomic_write_json(self.path / MANIFEST, data)

    def finish(self, status: str, message: str | None = None) -> None:
        """Write the final manifest and release the lock."""
        try:
            self.write_manifest(status, message)
        finally:
            self._unlock()

    # --- context manager -------------------------------------------------

    def __enter__(self) -> RunDir:
        if self._lock_fh is None:
            self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self._lock_fh is None:  # already finished
            return False
        if exc_type is None:
            if self.status == "running":
                self.finish("complete")
            else:
                self._unlock()
            return False
        if issubclass(exc_type, KeyboardInterrupt):
            status, msg = "interrupted", "interrupted (Ctrl-C) before every result was written"
            if self.meta.get("message"):
                msg += f"; the run: {self.meta['message']}"
        else:
            text = str(exc) or exc_type.__name__
            status, msg = "failed", f"{exc_type.__name__}: {text}"
        with deferred_sigint():
            try:
                self.finish(status, msg)
            except OSError:
                self._unlock()  # the disk is gone: the original error matters more
        return False


@contextlib.contextmanager
def deferred_sigint():
    """Hold off Ctrl-C (SIGINT) and SIGTERM while the block runs; raise afterwards.

    Used where an interrupted write would lose what a run computed (the
    trajectory, the final manifest). Outside the main thread this is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []

    def handler(signum, frame):
        caught.append(signum)

    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)
    if caught:
        raise KeyboardInterrupt
