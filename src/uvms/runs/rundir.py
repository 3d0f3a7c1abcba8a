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


#: what a manifest's ``kind`` may be: the verbs that write run directories
KINDS = ("run", "compare", "stability")
#: files uvms writes into a run directory besides those a manifest lists (a run that was
#: killed before its final manifest, exports and pictures added later)
OWN_FILES = frozenset({
    MANIFEST, LOCK, "scenario.toml", "trajectory.npz", "trajectory.parquet", "metrics.json",
    "tracking.png", "errors.png", "effort.png", "ee_error.png", "ee_error_3d.png",
    "posture.png", "animation.mp4", "animation.gif", "report.html", "trajectory.csv",
    "trajectory.mat",
})  # fmt: skip


def _own_temp(name: str) -> bool:
    """A temporary file of :mod:`uvms.io`'s atomic writes (``.NAME.xxxx.tmp``)."""
    return name.startswith(".") and any(name.startswith(f".{o}.") for o in OWN_FILES)


def manifest_problem(data) -> str | None:
    """Why ``data`` (a parsed ``manifest.json``) is not a uvms manifest; None if it is.

    A uvms manifest is a JSON object with ``status`` one of :data:`STATUSES`, ``kind``
    one of :data:`KINDS` and ``files`` a list of ``{name, bytes, sha256}`` entries
    with relative names inside the directory.
    """
    if not isinstance(data, dict):
        return "it is not a JSON object"
    if data.get("status") not in STATUSES:
        return f"its status {data.get('status')!r} is not one of {list(STATUSES)}"
    if data.get("kind") not in KINDS:
        return f"its kind {data.get('kind')!r} is not one of {list(KINDS)}"
    files = data.get("files")
    if not isinstance(files, list):
        return "it has no list of files"
    for e in files + list(data.get("exports") or []):
        ok = isinstance(e, dict) and isinstance(e.get("name"), str) and e["name"]
        ok = ok and isinstance(e.get("sha256"), str) and isinstance(e.get("bytes"), int)
        if not ok:
            return f"its file entry {e!r} is not {{name, bytes, sha256}}"
        parts = Path(e["name"]).parts
        if Path(e["name"]).is_absolute() or ".." in parts:
            return f"its file entry {e['name']!r} points outside the directory"
    return None


def read_manifest(path: Path) -> dict | None:
    """The manifest of the directory ``path`` if it is a valid uvms manifest, else None."""
    import json

    try:
        data = json.loads((Path(path) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if manifest_problem(data) is None else None


def clearable(out: Path, flag: str = "--out") -> list[str]:
    """The files ``--overwrite`` may remove from ``out``; refuse anything else.

    ``out`` must hold a valid uvms manifest (:func:`manifest_problem`) whose every listed
    file is present; then the files it lists, its exports and uvms's own file names
    (:data:`OWN_FILES`) may go. Any other entry (a user's file, a subfolder such as
    ``.git``, a symbolic link) is foreign: :class:`RunDirError` names the first one, and
    nothing is removed. Symbolic links are never followed.
    """
    import json

    where = f"{flag} {str(out)!r}"
    fix = "--overwrite only clears uvms run directories: choose a new or empty directory, "
    fix += "or delete this one yourself"
    mpath = Path(out) / MANIFEST
    if not mpath.is_file() or mpath.is_symlink():
        raise RunDirError(f"{where} is not empty and is not a uvms run directory (no {MANIFEST}); "
                          + fix)  # fmt: skip
    try:
        data = json.loads(mpath.read_text(encoding="utf-8"))
        why = manifest_problem(data)
    except (OSError, ValueError) as exc:
        why = f"it cannot be read as JSON ({exc})"
    if why is not None:
        raise RunDirError(f"{where} is not a uvms run directory: its {MANIFEST} is not a uvms "
                          f"manifest ({why}); " + fix)  # fmt: skip
    listed = [e["name"] for e in data["files"]] + [e["name"] for e in data.get("exports") or []]
    for name in [e["name"] for e in data["files"]]:
        p = Path(out) / name
        if p.is_symlink() or not p.is_file():
            raise RunDirError(f"{where} is not a uvms run directory as its {MANIFEST} says: the "
                              f"listed file {name!r} is missing; " + fix)  # fmt: skip
    allowed = set(listed) | OWN_FILES
    remove = []
    for root, dirs, files in os.walk(out, followlinks=False):
        rel_root = Path(root).relative_to(out)
        for d in sorted(dirs):
            if os.path.islink(os.path.join(root, d)):
                files.append(d)  # a link is removed as a link, never followed
        dirs[:] = [d for d in dirs if not os.path.islink(os.path.join(root, d))]
        for f in sorted(files):
            rel = (rel_root / f).as_posix()
            if rel in allowed or (rel_root == Path(".") and _own_temp(f)):
                remove.append(rel)
            else:
                raise RunDirError(
                    f"{where}: {rel!r} is not a file of this uvms run (its {MANIFEST} does not "
                    "list it), so --overwrite would lose it; move it away or choose another "
                    "directory"
                )
    return [r for r in remove if r != LOCK]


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
        self.meta.setdefault("kind", "run")  # every manifest names the verb that wrote it
        self.flag = flag
        self.status = "new"
        self._lock_fh = None

    # --- opening ---------------------------------------------------------

    def open(self) -> RunDir:
        """Create and lock the directory, refuse it if not empty, write ``running``."""
        out, flag = self.path, self.flag
        _check_path(out, flag)
        if self.overwrite and out.is_symlink():
            raise RunDirError(
                f"{flag} {str(out)!r} is a symbolic link (to {os.readlink(out)!r}); --overwrite "
                "never clears through a link: give the real directory, or a new one"
            )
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
                self._clear(clearable(out, flag))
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
        """Remove ``names`` (files, relative paths), then the folders they leave empty."""
        dirs = set()
        for name in names:
            p = self.path / name
            try:
                p.unlink()
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise RunDirError(
                    f"--overwrite: cannot remove {str(p)!r} ({_reason(exc)})"
                ) from None
            dirs.update(q for q in p.relative_to(self.path).parents if q != Path("."))
        for d in sorted(dirs, key=lambda q: len(q.parts), reverse=True):
            with contextlib.suppress(OSError):
                (self.path / d).rmdir()  # only if empty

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


# --- reading a run directory back -------------------------------------------


def verify(run_dir, *, check: bool = True, warn=None) -> dict:
    """Check every file a run directory's manifest lists against its size and sha256.

    Returns the manifest (empty if the directory has none: nothing to check). A file
    whose size or sha256 differs from what the run wrote raises :class:`RunDirError`
    naming it; a listed file that is missing is left to the reader that needs it.
    ``check=False`` (``--no-verify``) skips the check and calls ``warn(text)``.
    """
    d = Path(run_dir)
    data = read_manifest(d)
    if data is None:
        return {}
    if not check:
        if warn is not None:
            warn(f"--no-verify: the files of {str(d)!r} are not checked against {MANIFEST}")
        return data
    for e in data["files"]:
        p = d / e["name"]
        if not p.is_file():
            continue
        if p.stat().st_size != e["bytes"] or sha256(p) != e["sha256"]:
            raise RunDirError(
                f"{str(p)!r} differs from what the run wrote (size or sha256 does not match "
                f"{MANIFEST}): it was changed or corrupted afterwards; run the scenario again, "
                "or pass --no-verify to read it anyway"
            )
    return data


def check_target(run_dir, target, *, overwrite: bool, flag: str = "--out") -> None:
    """Refuse to write ``target`` over a run's own file, or over any file unless ``overwrite``.

    A run's own files are its manifest, its lock and every file the manifest lists;
    no flag writes over them (a missing one, e.g. the Parquet trajectory of an older
    run, may be written again). Any other existing file needs ``overwrite``.
    """
    d, t = Path(run_dir).resolve(), Path(target)
    if t.is_symlink():
        raise RunDirError(f"{flag} {str(target)!r} is a symbolic link; give a plain file path")
    data = read_manifest(d) or {}
    own = {MANIFEST, LOCK} | {e["name"] for e in data.get("files", [])}
    rt = t.resolve()
    for name in sorted(own):
        if rt == (d / name).resolve() and t.exists():  # a missing one may be restored
            raise RunDirError(
                f"{flag} {str(target)!r} is the run's own {name} (listed in its {MANIFEST}); "
                "uvms never writes over a run's results: choose another file name"
            )
    if t.exists() and not overwrite:
        raise RunDirError(
            f"{flag} {str(target)!r} exists already; pass --overwrite to replace it, or choose "
            "another file name"
        )
