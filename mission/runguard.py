"""Run folders are never overwritten silently (SPEC section 3) and never shared by two runs.

:func:`claim_run_folder` decides where a run writes:

- an explicit ``--out DIR`` that does not exist, or exists empty, is written directly;
- an explicit ``--out DIR`` that holds files is refused (:class:`~planning.errors.InputError`)
  unless ``force``: then the run writes into a temporary sibling (``.DIR.tmp-XXXX``) and
  :meth:`RunFolder.commit` swaps it in at the end (rename the old folder aside, rename the
  new one in, remove the old), so a run killed halfway leaves the old folder whole and
  never a mix of two runs;
- the default folder (no ``--out``) gets a fresh name per run: ``runs/NAME``, else
  ``runs/NAME-2``, ``runs/NAME-3``, ... (the first that can be created anew).

Every claim holds a lock file beside the folder, ``.DIR.lock`` (created exclusively, holding
the owner's pid); a second run for the same folder fails with a clear error while the owner
lives. A lock left by a process that no longer exists is taken over.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from planning.errors import InputError


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.lock"


def _take_lock(folder: Path, field: str) -> Path:
    """Create the folder's lock file exclusively (or take over a dead owner's)."""
    lock = _lock_path(folder)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                owner = int(lock.read_text(encoding="utf-8").split()[0])
            except (OSError, ValueError, IndexError):
                owner = -1
            if owner != os.getpid() and _pid_alive(owner):
                raise InputError(f"another run (pid {owner}) is writing this run folder; wait for it or "
                                 f"choose another --out (lock file {lock})", file=str(folder), field=field) from None
            try:
                lock.unlink()  # a dead owner's lock
            except FileNotFoundError:
                pass
            continue
        except OSError as err:
            raise InputError(f"cannot create the run folder's lock file {lock} ({err.strerror or err})",
                             file=str(folder), field=field) from None
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(f"{os.getpid()}\n")
        return lock
    raise InputError(f"cannot take the lock file {lock}", file=str(folder), field=field)


@dataclass
class RunFolder:
    """A claimed run folder: the run writes into ``write_dir``; :meth:`commit` makes it
    ``target`` (a no-op when they are the same); :meth:`release` drops the lock (and a
    temporary folder that was never committed)."""

    target: Path
    write_dir: Path
    lock: Optional[Path]
    replaces: bool = False  # write_dir is a temporary sibling that replaces target at commit

    def commit(self) -> Path:
        if self.replaces and self.write_dir != self.target:
            old = None
            if self.target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old-", dir=self.target.parent))
                os.rmdir(old)
                os.rename(self.target, old)
            os.rename(self.write_dir, self.target)
            self.write_dir = self.target
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        return self.target

    def release(self) -> None:
        if self.replaces and self.write_dir != self.target:
            shutil.rmtree(self.write_dir, ignore_errors=True)
        if self.lock is not None:
            try:
                self.lock.unlink()
            except FileNotFoundError:
                pass
            self.lock = None

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _check_parent(folder: Path, field: str) -> None:
    parent = folder.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot create its parent folder ({err.strerror or err})", file=str(folder),
                         field=field) from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError("cannot write in its parent folder (permission denied)", file=str(folder), field=field)


def claim_run_folder(out: Optional[Path], force: bool = False, default: Optional[Path] = None,
                     field: str = "--out") -> RunFolder:
    """Claim the run folder ``out`` (or a fresh one named after ``default``); see the module doc."""
    if out is None:
        return _claim_fresh(Path(default or "runs/run"), field)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError("exists and is not a folder", file=str(folder), field=field)
    _check_parent(folder, field)
    lock = _take_lock(folder, field)
    try:
        if folder.is_dir() and any(folder.iterdir()):
            if not force:
                raise InputError("the run folder exists and holds files: add --force to replace it, or "
                                 "choose another --out", file=str(folder), field=field)
            tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
            return RunFolder(folder, tmp, lock, replaces=True)
        folder.mkdir(exist_ok=True)
        _probe(folder, field)
        return RunFolder(folder, folder, lock)
    except BaseException:
        lock.unlink(missing_ok=True)
        raise


def _claim_fresh(base: Path, field: str) -> RunFolder:
    _check_parent(base, field)
    for n in range(1, 10000):
        folder = base if n == 1 else base.with_name(f"{base.name}-{n}")
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise InputError(f"cannot create the run folder ({err.strerror or err})", file=str(folder),
                             field=field) from None
        try:
            lock = _take_lock(folder, field)
        except InputError:
            continue
        return RunFolder(folder, folder, lock)
    raise InputError("no free run folder name", file=str(base), field=field)


def _probe(folder: Path, field: str) -> None:
    """Fail now, not after the run, when files cannot be written into ``folder``."""
    try:
        fd, name = tempfile.mkstemp(prefix=".write-test-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError as err:
        raise InputError(f"cannot write into the run folder ({err.strerror or err})", file=str(folder),
                         field=field) from None
