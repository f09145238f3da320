"""Training checkpoints: model, optimizer, counters, config, RNG states and the environments' state.

A training checkpoint is an ordinary model checkpoint (:mod:`mtnav.models.checkpoint`: ``mtnav eval --agent``
reads it) whose ``extra`` holds the rest of the run as plain data, so it loads with ``weights_only=True``.
Resuming must give the run that was never interrupted (on CPU), so besides the RNGs of torch, numpy and Python
it stores the vector env's episode state — its arrays, memories, current episodes and generator — and the
policy's LSTM state: the resumed run continues mid-episode exactly where the checkpoint was taken.

Files: ``checkpoints/ckpt-<step>.pt`` (the last ``keep_last`` are kept) and ``checkpoints/best.pt`` (the best
on **val**, by success then SPL); written atomically, so a run killed at any moment leaves only whole files.
"""

from __future__ import annotations

import random
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from mtnav.env.episodes import EpisodeSpec
from mtnav.env.memory import AgentMemory
from mtnav.fileio import remove_stale_temps
from mtnav.models.checkpoint import CheckpointError, read_checkpoint, save_checkpoint

TRAIN_KIND = "mtnav-train-state"
CKPT_RE = re.compile(r"^ckpt-(\d+)\.pt$")
BEST = "best.pt"
BROKEN_SUFFIX = ".broken"  # an unreadable checkpoint set aside by resume (no longer matches CKPT_RE)
# Env attributes that are rebuilt from the dataset and config, never part of the snapshot.
_ENV_STATIC = {"config", "provider", "bank", "train_scenes", "single_observation_space", "single_action_space",
               "observation_space", "action_space", "_embeddings", "_episodes", "num_envs", "render_mode",
               "metadata", "spec", "closed", "_np_random_seed"}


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
def _to_plain(name: str, value: Any) -> Any:
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError(f"env attribute {name!r} is an object array: the snapshot cannot store it")
        return torch.from_numpy(value.copy())
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if isinstance(value, AgentMemory):
        return {k: _to_plain(f"{name}.{k}", v) for k, v in vars(value).items() if k != "config"}
    if isinstance(value, list) and all(v is None or isinstance(v, EpisodeSpec) for v in value):
        return [None if v is None else [v.scene, v.start, v.target, v.episode_id] for v in value]
    raise TypeError(f"env attribute {name!r} of type {type(value).__name__}: the snapshot cannot store it")


def env_state(env: Any) -> dict[str, Any]:
    """A vector env's dynamic state as tensors and plain values (its generator included)."""
    out = {k: _to_plain(k, v) for k, v in vars(env).items() if k not in _ENV_STATIC and k != "_np_random"}
    out["_np_random"] = env.np_random.bit_generator.state
    return out


def _restore(target: Any, name: str, value: Any) -> Any:
    current = getattr(target, name, None)
    if isinstance(current, np.ndarray):
        arr = value.numpy()
        if arr.shape != current.shape:
            raise CheckpointError(f"env state {name!r} has shape {arr.shape}, the env has {current.shape} "
                                  "(a different num_envs or dataset?)")
        return arr.astype(current.dtype, copy=True)
    if isinstance(current, AgentMemory):
        for k, v in value.items():
            setattr(current, k, _restore(current, k, v))
        return current
    if name == "_specs":
        return [None if v is None else EpisodeSpec(v[0], int(v[1]), int(v[2]), v[3]) for v in value]
    return value


def set_env_state(env: Any, state: dict[str, Any]) -> None:
    for name, value in state.items():
        if name == "_np_random":
            env.np_random.bit_generator.state = value
        else:
            setattr(env, name, _restore(env, name, value))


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
            warnings.warn(f"{bad}: unreadable ({why}); set aside as {bad.name}{BROKEN_SUFFIX}, resuming from "
                          f"{path.name}", stacklevel=2)
        return path, payload
    if refused:
        raise CheckpointError(f"{folder}: no checkpoint reads, cannot resume: "
                              + "; ".join(f"{p.name}: {why}" for p, why in refused))
    return None
