"""Saving and restoring a model with its config inside, so a checkpoint alone rebuilds the model.

The file is a ``torch.save`` of plain data — format tag, version, the config as a dict, the state dict and an
``extra`` dict for the caller (step counts, optimizer state: tensors and plain values only) — and is read back
with ``torch.load(weights_only=True)``, which refuses to run code from a file. Writes are atomic. A file that is
not such a checkpoint is refused with a message naming it, and so is one whose weights hold NaN or inf (a run
that diverged, a damaged file): such a model acts on garbage and would score 0 without a word.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from mtnav.constants import NUM_CLASSES
from mtnav.errors import CheckpointError, MissingFileError
from mtnav.fileio import atomic_path, load_refusal
from mtnav.config.model import ModelConfig
from mtnav.models.policy import build_policy

FORMAT = "mtnav-model"
VERSION = 1


def save_checkpoint(path: str | Path, model: nn.Module, extra: dict[str, Any] | None = None) -> Path:
    """Write ``model`` (its ``cfg`` and weights) and ``extra`` to ``path`` atomically."""
    cfg: ModelConfig = model.cfg
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": cfg.to_dict(),
        "state_dict": model.state_dict(),
        "extra": dict(extra or {}),
    }
    path = Path(path)
    # through a Python file: a full disk is then an OSError (ENOSPC), which atomic_path reports as one, where
    # torch's own writer says only "unexpected pos" (inline_container.cc)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        torch.save(payload, f)
    return path


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's raw payload, validated; a missing, corrupt or foreign file is an error naming it."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"checkpoint not found: {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a damaged file (zip, pickle, EOF, runtime)
        raise CheckpointError(f"{path}: not a readable mtnav model checkpoint ({load_refusal(e)})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an mtnav model checkpoint (no format tag {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {payload.get('version')!r}, this mtnav reads {VERSION}")
    for key in ("config", "state_dict"):
        if not isinstance(payload.get(key), dict):
            raise CheckpointError(f"{path}: checkpoint lacks its {key!r}")
    bad = non_finite(payload["state_dict"])
    if bad:
        raise CheckpointError(f"{path}: weights hold non-finite values (NaN or inf) in {len(bad)} tensor(s), e.g. "
                              f"{bad[0]!r}: the run that wrote it diverged or the file is damaged")
    return payload


def non_finite(state_dict: dict[str, Any]) -> list[str]:
    """Names of the floating-point tensors of a state dict that hold NaN or inf."""
    return [k for k, t in state_dict.items()
            if isinstance(t, torch.Tensor) and t.is_floating_point() and not bool(torch.isfinite(t).all())]


def load_checkpoint(path: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """``(model, extra)`` restored from ``path``; the model is in eval mode, on the CPU."""
    payload = read_checkpoint(path)
    try:
        cfg = ModelConfig.from_stored(payload["config"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: checkpoint config is invalid: {e}") from None
    placeholder = torch.zeros(NUM_CLASSES, cfg.embedding_dim) if cfg.zero_shot else None  # overwritten below
    model = build_policy(cfg, class_embeddings=placeholder)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise CheckpointError(f"{path}: weights do not fit the model its config describes: {e}") from None
    model.eval()
    return model, payload.get("extra", {})
