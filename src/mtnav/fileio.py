"""Writing files so that an interrupted write never leaves a half-written file under the real name."""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

# The temporary names ``atomic_path`` makes: ``.<name>.<8 random characters>.tmp`` (mkstemp's pattern).
TEMP_RE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write text under a temporary name in the same folder, then rename it into place."""
    atomic_write_bytes(path, text.encode())


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``, on error removed.

    For writers that want a file name (h5py, imageio, matplotlib) rather than bytes.
    """
    path = Path(path)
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
        raise FileNotFoundError(f"{path}: no such {what}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None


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
            print(f"{folder}: {holder} holds the lock on this folder; waiting for it to finish", file=sys.stderr)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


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
