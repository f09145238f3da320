"""Training checkpoints: model, optimizer, counters, config, RNG states and the environments' state.

A training checkpoint is an ordinary model checkpoint (:mod:`mtnav.models.checkpoint`: ``mtnav eval --agent``
reads it) whose ``extra`` holds the rest of the run as plain data, so it loads with ``weights_only=True``.
Resuming must give the run that was never interrupted (on CPU), so besides the RNGs of torch, numpy and Python
it stores the vector env's episode state — its arrays, memories, current episodes and generator — and the
policy's LSTM state: the resumed run continues mid-episode exactly where the checkpoint was taken. The window of
the last episodes' metrics behind the logged curves is stored too (``episode_stats``), so the resumed run also
logs what the uninterrupted one would.

Files: ``checkpoints/ckpt-<step>.pt`` (the last ``keep_last`` are kept) and ``checkpoints/best.pt`` (the best
on **val**, by success then SPL); written atomically, so a run killed at any moment leaves only whole files.
"""

from __future__ import annotations

import logging
import random
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from mtnav.fileio import remove_stale_temps
from mtnav.models.checkpoint import CheckpointError, read_checkpoint, save_checkpoint

log = logging.getLogger(__name__)

TRAIN_KIND = "mtnav-train-state"
CKPT_RE = re.compile(r"^ckpt-(\d+)\.pt$")
BEST = "best.pt"
BROKEN_SUFFIX = ".broken"  # an unreadable checkpoint set aside by resume (no longer matches CKPT_RE)


# ------------------------------------------------------------------------------------------------------- RNG
def rng_state(extra_generators: dict[str, np.random.Generator] | None = None) -> dict[str, Any]:
    """The global RNGs (torch CPU and CUDA, numpy, Python) and any named numpy generators."""
    out: dict[str, Any] = {"torch": torch.get_rng_state(), "numpy": _np_legacy_state(), "python": random.getstate()}
    if torch.cuda.is_available():
        out["cuda"] = torch.cuda.get_rng_state_all()
    for name, gen in (extra_generators or {}).items():
        out[f"gen:{name}"] = gen.bit_generator.state
    return out


def set_rng_state(state: dict[str, Any], extra_generators: dict[str, np.random.Generator] | None = None) -> None:
    torch.set_rng_state(state["torch"])
    kind, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    for name, gen in (extra_generators or {}).items():
        gen.bit_generator.state = state[f"gen:{name}"]


def _np_legacy_state() -> tuple:
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return kind, torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)


# ------------------------------------------------------------------------------------------------ env state
def env_state(env: Any) -> dict[str, Any]:
    """A vector env's :meth:`state_dict` with its arrays as tensors (a ``weights_only`` checkpoint holds them);
    nested states (one per env worker) are converted alike."""
    return _tensors(env.state_dict())


def set_env_state(env: Any, state: dict[str, Any]) -> None:
    """Restore :func:`env_state`; a state that does not fit the env is a :class:`CheckpointError`."""
    try:
        env.load_state_dict(_arrays(state))
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"the checkpoint's env state does not fit this env: {e}") from None


def _tensors(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _tensors(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_tensors(v) for v in value]
    if isinstance(value, np.ndarray) and value.dtype != object:
        return torch.from_numpy(value)
    return value


def _arrays(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _arrays(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_arrays(v) for v in value]
    if isinstance(value, torch.Tensor):
        return value.numpy()
    return value


# ------------------------------------------------------------------------------------------------ files
def checkpoint_files(folder: Path) -> list[tuple[int, Path]]:
    """``(step, path)`` of the periodic checkpoints, oldest first."""
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := CKPT_RE.match(p.name))]
    return sorted(found)


def save_train_state(folder: Path, step: int, model: nn.Module, extra: dict[str, Any], keep_last: int) -> Path:
    """Write ``ckpt-<step>.pt`` atomically, then drop all but the newest ``keep_last``."""
    path = folder / f"ckpt-{step:012d}.pt"
    save_checkpoint(path, model, {"kind": TRAIN_KIND, **extra})
    for _, old in checkpoint_files(folder)[:-keep_last]:
        old.unlink(missing_ok=True)
    return path


def save_best(folder: Path, model: nn.Module, extra: dict[str, Any]) -> Path:
    return save_checkpoint(folder / BEST, model, {"kind": TRAIN_KIND, **extra})


def load_train_state(path: Path) -> dict[str, Any]:
    """A training checkpoint's payload (``state_dict`` and ``extra``); a damaged or foreign file is refused."""
    payload = read_checkpoint(path)
    extra = payload.get("extra")
    if not isinstance(extra, dict) or extra.get("kind") != TRAIN_KIND:
        raise CheckpointError(f"{path}: a model checkpoint without training state: cannot resume from it")
    return payload


def load_latest_train_state(folder: Path) -> tuple[Path, dict[str, Any]] | None:
    """The newest checkpoint of ``folder`` that reads, and its payload; None when there is none at all.

    A newer one that does not read (cut short by a kill outside the atomic write, damaged, refused) is renamed to
    ``<name>.broken`` with a warning once an older one reads, so the run resumes from the last intact state and
    neither a later resume nor ``keep_last`` takes the broken file for a checkpoint. When none reads, nothing is
    renamed and the error lists them all. Temporary files of a killed write are removed first.
    """
    remove_stale_temps(folder)
    files = checkpoint_files(folder)
    refused: list[tuple[Path, str]] = []
    for _, path in reversed(files):
        try:
            payload = load_train_state(path)
        except CheckpointError as e:
            refused.append((path, str(e).removeprefix(f"{path}: ")))
            continue
        for bad, why in refused:
            bad.rename(bad.with_name(bad.name + BROKEN_SUFFIX))
            log.warning("%s: unreadable (%s); set aside as %s%s, resuming from %s", bad, why, bad.name,
                        BROKEN_SUFFIX, path.name)
        return path, payload
    if refused:
        raise CheckpointError(f"{folder}: no checkpoint reads, cannot resume: "
                              + "; ".join(f"{p.name}: {why}" for p, why in refused))
    return None
