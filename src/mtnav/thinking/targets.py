"""How the target ``p`` enters a thinking: a one-hot class index (MT) or a semantic embedding (MT-ZS).

MT encodes the target as a one-hot over the 22 classes, which fixes the classes a model can be asked for. MT-ZS
(paper, appendix C) replaces it with the target's semantic embedding (GloVe or a sentence embedding), unit-length
so that its scale does not depend on the embedding source, and any name with an embedding becomes a valid target.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F

from mtnav.constants import NUM_CLASSES
from mtnav.thinking.base import InputSpec

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig


def target_input(cfg: ModelConfig) -> InputSpec:
    """The observation key carrying the target under ``cfg``."""
    if cfg.zero_shot:
        return InputSpec("target_embedding", (cfg.embedding_dim,))
    return InputSpec("target", (), "int64")


def target_code_size(cfg: ModelConfig) -> int:
    """Width of :func:`target_code`."""
    return cfg.embedding_dim if cfg.zero_shot else NUM_CLASSES


def target_code(obs: dict[str, torch.Tensor], cfg: ModelConfig) -> torch.Tensor:
    """``(B, target_code_size)``: one-hot target (MT) or the unit-length target embedding (MT-ZS)."""
    if cfg.zero_shot:
        return F.normalize(obs["target_embedding"].float(), dim=-1)
    target = obs["target"].reshape(-1, 1).long()
    # scatter rather than F.one_hot: same result, a tenth of the cost at batch 1 (one step per env step)
    return torch.zeros(target.shape[0], NUM_CLASSES, device=target.device).scatter_(1, target, 1.0)
