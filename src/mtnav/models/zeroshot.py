"""MT-ZS: blinding the detector to the unseen classes of a split (the splits are in :mod:`mtnav.contracts`).

"Unseen objects cannot be recognized by detectors during training" (the paper's appendix C): :func:`blind_objects`
zeroes the rows of the unseen classes in the ``objects`` observation (numpy or torch), as if the detector had
never fired on them. What the env shows a zero-shot agent of its target (never a one-hot, only the embedding's
similarities) is :mod:`mtnav.env.zeroshot`'s; :func:`zero_shot_view` builds it for a model. The splits themselves (``18/4``, ``14/8``: which classes of which room type are unseen) are
:mod:`mtnav.contracts.zeroshot`'s, re-exported here for MT-ZS users.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
import torch

from mtnav.config.model import ModelConfig
from mtnav.constants import CLASS_INDEX, TARGET_CLASSES
from mtnav.env.zeroshot import ZeroShotView
from mtnav.contracts.zeroshot import (  # noqa: F401  (re-exported)
    ROOM_GOALS, UNSEEN_BY_ROOM, ZS_SPLITS, seen_classes, seen_goals, unseen_classes,
)

Objects = TypeVar("Objects", np.ndarray, torch.Tensor)


def zero_shot_view(cfg: ModelConfig, mode: str, detector: str = "open",
                   embeddings: np.ndarray | torch.Tensor | None = None) -> ZeroShotView | None:
    """The env's view of the target for model ``cfg`` (None unless it is zero-shot): its class embeddings (the
    model's buffer, or ``cfg.embeddings``), its split, ``mode`` (``train`` blinds the unseen classes) and the
    evaluation's ``detector`` (task option ``zs_detector``)."""
    if not cfg.zero_shot:
        return None
    if embeddings is None:
        from mtnav.models.embeddings import class_embedding_matrix

        embeddings = class_embedding_matrix(cfg.embeddings, cfg.embedding_dim)
    table = embeddings.detach().cpu().numpy() if isinstance(embeddings, torch.Tensor) else np.asarray(embeddings)
    return ZeroShotView.build(table, cfg.zs_split, mode, detector)


def unseen_mask(split: str) -> np.ndarray:
    """``(22,)`` bool, True on the unseen classes' rows."""
    mask = np.zeros(len(TARGET_CLASSES), dtype=bool)
    mask[[CLASS_INDEX[c] for c in unseen_classes(split)]] = True
    return mask


def blind_objects(objects: Objects, split: str) -> Objects:
    """A copy of ``objects`` ``(..., 22, 262)`` with the unseen classes' rows zeroed (training-time detector)."""
    mask = unseen_mask(split)
    if isinstance(objects, torch.Tensor):
        keep = torch.as_tensor(~mask, device=objects.device).to(objects.dtype)
        return objects * keep[:, None]
    return objects * (~mask).astype(objects.dtype)[:, None]
