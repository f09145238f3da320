"""Writing files so that an interrupted write never leaves a half-written file under the real name.

A write that finds the disk full raises :class:`~mtnav.errors.DiskFullError` naming the file (one line on the
command line instead of an ``OSError``, HDF5 or torch traceback), after removing what it had half-written: the
file under the real name is still the previous, whole one.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import re
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mtnav.errors import BadFileError, DiskFullError, InUseError, MissingFileError

log = logging.getLogger(__name__)

# The temporary names ``atomic_path`` makes: ``.<name>.<8 random characters>.tmp`` (mkstemp's pattern).
TEMP_RE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write text under a temporary name in the same folder, then rename it into place."""
    atomic_write_bytes(path, text.encode())


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write bytes under a temporary name in the same folder, then rename it into place (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``, on error removed.

    For writers that want a file name (h5py, imageio, matplotlib) rather than bytes. A full disk met in the block
    is a :class:`DiskFullError` naming ``path``.
    """
    path = Path(path)
    with naming_full_disk(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        try:
            yield tmp_path
            os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; a dataset is for everyone who may read it
            os.replace(tmp_path, path)
        except BaseException:
            tmp_path.unlink(missing_ok=True)
            raise


@contextlib.contextmanager
def atomic_hdf5(path: str | Path) -> Iterator[Any]:
    """Yield a new ``h5py.File`` built in memory; once the block ends it is written to ``path`` atomically.

    For small files with chunked (compressed) datasets: HDF5 writes their chunks when a dataset object is
    dropped, where a full disk is an ignored exception and the file may close short of its data. In memory
    nothing fails; the one write to disk then raises a :class:`DiskFullError` naming ``path``.
    """
    import h5py

    with naming_full_disk(path):
        # HDF5's in-memory driver (as fast as a file): the name only tells open files apart, nothing touches it
        f = h5py.File(f"{path}.{uuid.uuid4().hex}.in-memory", "w", driver="core", backing_store=False)
        try:
            yield f
            f.flush()
            image = f.id.get_file_image()
        finally:
            f.close()
        atomic_write_bytes(path, image)


def append_text(path: str | Path, text: str) -> None:
    """Append ``text`` to ``path`` whole or not at all: a failed write (a full disk) cuts the file back to its old
    length, so a log never ends in half a line. A full disk is a :class:`DiskFullError` naming the file."""
    path = Path(path)
    data = memoryview(text.encode())
    with naming_full_disk(path):
        existed = path.exists()
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            size = os.fstat(fd).st_size
            try:
                while data:
                    data = data[os.write(fd, data):]
            except BaseException:
                os.ftruncate(fd, size)
                if not existed:
                    path.unlink(missing_ok=True)
                raise
        finally:
            os.close(fd)


# A full disk, or a full quota: the errno of an OSError, or the text that HDF5 (through h5py) and torch wrap it in.
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
DISK_FULL_TEXTS = ("No space left on device", "Disk quota exceeded")


def is_disk_full(e: BaseException | None) -> bool:
    """Whether ``e`` says that a write found the disk (or the user's quota) full, itself or by the error it was
    raised over (torch's zip writer, closing, raises "unexpected pos" over the ENOSPC of the write)."""
    seen: set[int] = set()
    while isinstance(e, (OSError, RuntimeError)) and id(e) not in seen:
        if isinstance(e, DiskFullError) or (isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS):
            return True
        if any(t in str(e) for t in DISK_FULL_TEXTS):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def disk_full_error(path: str | Path, then: str = "free some space and run again") -> DiskFullError:
    """The one-line error for a full disk met while writing ``path`` (a file, or a folder of files); ``then`` says
    what to do."""
    return DiskFullError(f"{path}: cannot write, the disk is full (no space left on device); {then}", str(path))


@contextlib.contextmanager
def naming_full_disk(path: str | Path) -> Iterator[None]:
    """Run the block; a full disk met in it is raised as a :class:`DiskFullError` naming ``path`` (the file or
    folder being written), unless it already is one; other errors pass unchanged."""
    try:
        yield
    except DiskFullError:
        raise
    except (OSError, RuntimeError) as e:
        if not is_disk_full(e):
            raise
        raise disk_full_error(path) from e


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_json(path: str | Path, what: str = "file") -> object:
    """Parse a JSON file; a missing file or invalid JSON is an error naming the file (``what`` says which kind)."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise MissingFileError(f"{path}: no such {what}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise BadFileError(f"{path}: not valid JSON ({e})") from None


def stale_temps(folder: str | Path) -> list[Path]:
    """Temporary files ``atomic_path`` left in ``folder`` (not below it) when its process was killed mid-write."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if TEMP_RE.match(p.name) and p.is_file())


def remove_stale_temps(folder: str | Path) -> int:
    """Delete the temporary files a killed writer left in ``folder``; call it only while no one else writes there
    (under ``exclusive_lock``, or in a run folder being resumed). Returns how many were removed."""
    n = 0
    for p in stale_temps(folder):
        p.unlink(missing_ok=True)
        n += 1
    return n


@contextlib.contextmanager
def exclusive_lock(folder: str | Path, holder: str = "another process") -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``folder`` itself (no lock file to leave behind) for the block.

    Two writers of one folder (two dataset builds) then run one after the other instead of interleaving; the
    second says that it waits. The kernel drops the lock when its holder dies, even by kill -9. Where ``fcntl``
    is missing (Windows) the block runs unlocked.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.warning("%s: %s holds the lock on this folder; waiting for it to finish", folder, holder)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


RUN_LOCK_FILE = "run.lock"  # in a run folder: the pid and command of the process that writes it
_HELD: dict[str, tuple[int, int]] = {}  # resolved folder -> (descriptor, depth) of the run locks this process holds


@contextlib.contextmanager
def run_lock(folder: str | Path, what: str = "mtnav train") -> Iterator[None]:
    """Hold ``folder``'s one-writer lock for the block, or refuse at once with :class:`InUseError` naming the pid
    that holds it.

    The lock is an ``flock`` on ``folder/run.lock``, which records the holder's pid and command: the kernel drops
    it when its holder exits by any means, kill -9 included, so a lock left by a dead process is simply taken over
    (its file is rewritten). Re-entrant within one process (a report's job holds its run's lock while it trains
    the run). Where ``fcntl`` is missing (Windows) a recorded pid that is still alive refuses instead.
    """
    folder = Path(folder)
    key = str(folder.resolve())
    if key in _HELD:
        fd, depth = _HELD[key]
        _HELD[key] = (fd, depth + 1)
        try:
            yield
        finally:
            fd, depth = _HELD[key]
            _HELD[key] = (fd, depth - 1)
        return
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / RUN_LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        _take(fd, path, what)
        record = f"{os.getpid()} {what}\n".encode()
        os.pwrite(fd, record, 0)  # never empty in between: a process refused meanwhile still reads a pid
        os.ftruncate(fd, len(record))
        _HELD[key] = (fd, 1)
        try:
            yield
        finally:
            del _HELD[key]
    finally:
        os.close(fd)  # closing the descriptor releases the lock; the file stays (the next holder rewrites it)


def _take(fd: int, path: Path, what: str) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX: a live recorded pid refuses
        pid = _holder(path)[0]
        if pid is not None and pid != os.getpid() and _alive(pid):
            raise InUseError(_in_use(path, *_holder(path), what)) from None
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise InUseError(_in_use(path, *_holder(path), what)) from None


def _holder(path: Path) -> tuple[int | None, str]:
    """The pid and command the lock file records (read again briefly while its new holder writes it)."""
    for _ in range(10):
        try:
            pid, _, command = path.read_text().splitlines()[0].strip().partition(" ")
            return int(pid), command
        except (OSError, ValueError, IndexError):
            time.sleep(0.02)
    return None, ""


def _alive(pid: int) -> bool:  # pragma: no cover - the fallback where fcntl is missing
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _in_use(path: Path, pid: int | None, command: str, what: str) -> str:
    holder = f"process {pid}" + (f" ({command})" if command else "") if pid is not None else "another process"
    return (f"{path.parent}: this run folder is in use by {holder}; {what} would write into it too. Wait for that "
            f"process to end (or stop it), or give another run folder")


def load_refusal(e: BaseException) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, in one line, without torch's advice to retry with
    ``weights_only=False`` (which would run whatever code the file holds)."""
    text = str(e)
    if "Weights only load failed" in text:
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        reasons = [ln for ln in lines if "weights_only" not in ln and "Weights only load failed" not in ln
                   and "documentation" not in ln]
        reason = reasons[0].removeprefix("WeightsUnpickler error: ") if reasons else "objects beyond tensors"
        return f"refused: it holds more than tensors and plain data ({reason.rstrip('.')})"
    first = text.strip().splitlines()[0] if text.strip() else ""
    return f"{type(e).__name__}: {first[:200]}" if first else type(e).__name__
