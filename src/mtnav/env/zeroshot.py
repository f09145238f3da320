"""What a zero-shot agent (MT-ZS) is told about its target: only its embedding.

An MT agent is told its target as a class index: the ``objects`` observation marks the target's row (the indicator
column), and everything that reads "the target's detection" (the Done gate, the TOMG memory's admission of a node,
the search reward R_s) reads that row. A zero-shot agent must not be told which class it is after, except through
the target's embedding (the paper's appendix C; COS-ZSON, which MT-ZS follows). So for a zero-shot model:

- the indicator column holds, on every row, the cosine similarity of that row's class embedding to the target's
  (the search thinking's own signal), never a one-hot;
- the target's detection is the zero-shot model's own target signal: over the rows, the largest
  ``confidence x max(similarity, 0)``; the TOMG memory admits, and R_s pays on, that signal, and the TOMG node
  records that row's box;
- the detector never reports the unseen classes while training (``blind`` rows zeroed, the appendix: "unseen objects
  cannot be recognized by detectors during training"); at evaluation it reports them (``zs_detector=open``, an
  open-vocabulary detector, the default: the paper says "during training") or not (``zs_detector=blind``).

The metrics may still use the ground truth (SSR's "seen" is the target's own row or its visibility), since they
are not inputs of the agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtnav.constants import CLASS_INDEX, NUM_CLASSES
from mtnav.contracts import BOX_COLUMNS, CONFIDENCE_COLUMN, TARGET_INDICATOR_COLUMN, unseen_classes


@dataclass(frozen=True)
class ZeroShotView:
    """The target signal of a zero-shot model: class similarities, and the rows the detector never reports."""

    similarity: np.ndarray  # (22, 22) float32: cos(embedding of class i, embedding of class j)
    blind: np.ndarray  # (22,) bool: the rows the detector does not report

    @classmethod
    def build(cls, embeddings: np.ndarray, split: str, mode: str, detector: str = "open") -> ZeroShotView:
        """The view of a model with class ``embeddings`` (22, E) on zero-shot ``split``: ``mode`` ``train`` blinds
        the unseen classes; ``eval`` blinds them only when ``detector`` is ``blind``."""
        e = np.asarray(embeddings, np.float64)
        if e.shape[0] != NUM_CLASSES:
            raise ValueError(f"class embeddings must have {NUM_CLASSES} rows, got {e.shape}")
        unit = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
        blind = np.zeros(NUM_CLASSES, bool)
        if mode == "train" or detector == "blind":
            blind[[CLASS_INDEX[c] for c in unseen_classes(split)]] = True
        return cls((unit @ unit.T).astype(np.float32), blind)

    def apply(self, objects: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rewrite ``objects`` (B, 22, 262) in place as the zero-shot agent sees them; return the target signal's
        confidence (B,) and box (B, 4)."""
        target = np.asarray(target, np.int64).reshape(-1)
        if self.blind.any():
            objects[:, self.blind, :] = 0.0
        sim = self.similarity[target]  # (B, 22)
        objects[:, :, TARGET_INDICATOR_COLUMN] = sim
        signal = objects[:, :, CONFIDENCE_COLUMN] * np.maximum(sim, 0.0)
        row = signal.argmax(1)
        at = np.arange(len(target))
        return signal[at, row].astype(np.float32), objects[at, row, BOX_COLUMNS]


__all__ = ["ZeroShotView"]
