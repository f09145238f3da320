"""Getting the alfworld wheel (for its real iTHOR grids) into a cache, without its dependencies.

``pip download --no-deps --require-hashes`` fetches exactly the pinned 356 KB wheel (alfworld's own dependencies,
TextWorld among them, are heavy and never needed: only the layout files are read). The wheel lands in
``<cache>/alfworld/`` under a temporary folder and is renamed into place, so an interrupted download never
leaves a half file that reads as the wheel. ``<cache>`` is ``$MTNAV_CACHE_DIR``, else ``$XDG_CACHE_HOME/mtnav``,
else ``~/.cache/mtnav``. ``MTNAV_NO_DOWNLOAD=1`` (or ``download=False``) means: use the cache or nothing.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ALFWORLD_REQUIREMENT = "alfworld==0.4.2"
ALFWORLD_WHEEL = "alfworld-0.4.2-py3-none-any.whl"
# PyPI's sha256 of that wheel: pip refuses any other file, and so does the cache.
ALFWORLD_SHA256 = "29affbea28f6041d1e8516ed3efd6b55becd52cfca4fb9dd5c75b9d6b8a56c2f"
DOWNLOAD_TIMEOUT_S = 180
NO_DOWNLOAD_ENV = "MTNAV_NO_DOWNLOAD"

Runner = Callable[..., subprocess.CompletedProcess]


def cache_dir() -> Path:
    """mtnav's cache folder (not created here)."""
    if os.environ.get("MTNAV_CACHE_DIR"):
        return Path(os.environ["MTNAV_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "mtnav"


def wheel_cache_path() -> Path:
    return cache_dir() / "alfworld" / ALFWORLD_WHEEL


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def downloads_allowed(download: bool = True) -> bool:
    return download and os.environ.get(NO_DOWNLOAD_ENV, "").strip().lower() not in ("1", "true", "yes")


@dataclass(frozen=True)
class Fetched:
    """Where the wheel is (None when there is none) and what happened, in words for warnings and summaries."""

    path: Path | None
    note: str


def download_wheel(dest: Path, runner: Runner = subprocess.run, timeout: float = DOWNLOAD_TIMEOUT_S) -> Path:
    """Run ``pip download`` for the pinned wheel into a temporary folder beside ``dest``, check it, rename it to
    ``dest``. Any failure is a ``RuntimeError`` saying why (pip's last lines included)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".download-", dir=dest.parent) as tmp:
        req = Path(tmp) / "requirements.txt"
        req.write_text(f"{ALFWORLD_REQUIREMENT} --hash=sha256:{ALFWORLD_SHA256}\n")
        out = Path(tmp) / "wheel"
        cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--require-hashes",
               "--disable-pip-version-check", "--no-input", "--retries", "1", "--timeout", "20",
               "-d", str(out), "-r", str(req)]
        try:
            proc = runner(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"pip download {ALFWORLD_REQUIREMENT} took over {timeout:.0f} s") from None
        except OSError as e:
            raise RuntimeError(f"cannot run pip ({e})") from None
        if proc.returncode != 0:
            lines = (proc.stderr or proc.stdout or "").strip().splitlines()
            errors = [ln.strip() for ln in lines if ln.strip().startswith("ERROR:")] or lines[-1:]
            offline = any("NewConnectionError" in ln or "Network is unreachable" in ln or "Temporary failure" in ln
                          for ln in lines)
            raise RuntimeError(f"pip download {ALFWORLD_REQUIREMENT} failed (exit {proc.returncode}"
                               f"{', no network?' if offline else ''}): {errors[-1] if errors else 'no output'}")
        got = out / ALFWORLD_WHEEL
        if not got.is_file():
            raise RuntimeError(f"pip download {ALFWORLD_REQUIREMENT} wrote no {ALFWORLD_WHEEL}")
        if sha256_of(got) != ALFWORLD_SHA256:
            raise RuntimeError(f"the downloaded {ALFWORLD_WHEEL} is not the pinned one (sha256 differs)")
        os.replace(got, dest)
    return dest


def fetch_wheel(download: bool = True, runner: Runner = subprocess.run) -> Fetched:
    """The cached wheel, downloading it first when it is missing (or not the pinned file) and downloads are allowed."""
    dest = wheel_cache_path()
    stale = ""
    if dest.is_file():
        if sha256_of(dest) == ALFWORLD_SHA256:
            return Fetched(dest, f"cached {dest}")
        stale = f"the cached {dest} is not the pinned wheel (sha256 differs); "
    if not downloads_allowed(download):
        why = "downloads are off (--no-download or MTNAV_NO_DOWNLOAD)"
        return Fetched(None, f"{stale}no cached {ALFWORLD_WHEEL} at {dest} and {why}")
    try:
        return Fetched(download_wheel(dest, runner), f"{stale}downloaded to {dest}")
    except RuntimeError as e:
        return Fetched(None, f"{stale}{e}")


__all__ = ["ALFWORLD_REQUIREMENT", "ALFWORLD_WHEEL", "ALFWORLD_SHA256", "NO_DOWNLOAD_ENV", "Fetched", "cache_dir",
           "wheel_cache_path", "downloads_allowed", "download_wheel", "fetch_wheel"]
