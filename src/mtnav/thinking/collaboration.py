"""Multiple thinking collaboration (MTC, paper eqs. 8-9): each thinking re-weighted by what all of them say.

Squeeze: every ``XT_o`` ``(B, C_x, 7, 7)`` is averaged over the 7x7 grid (SE-Net's squeeze; a tiled vector
thinking gives back its vector), the averages are concatenated and ``Z = ReLU(W_Z [...] + b_Z)``.
Excite: for each thinking ``XT_c = XT_o ⊙ σ(W_XT Z + b_XT)``, one gate per channel, the same at every cell —
the paper's "channel activation vector generated for each thinking". Adding a thinking adds rows to the
(stacked) excitation and widens ``W_Z``; the structure does not change. With one thinking there is nothing to
collaborate with, so the config refuses MTC there.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


class MultipleThinkingCollaboration(nn.Module):
    def __init__(self, channels: Sequence[int], hidden: int) -> None:
        super().__init__()
        if len(channels) < 2:
            raise ValueError(f"MTC needs at least two thinkings, got {len(channels)}")
        self.channels = [int(c) for c in channels]
        self.squeeze = nn.Linear(sum(self.channels), hidden)  # W_Z, b_Z
        self.excite = nn.Linear(hidden, sum(self.channels))  # every W_XT, b_XT stacked, in thinking order

    def gates(self, outputs: Sequence[torch.Tensor]) -> list[torch.Tensor]:
        """σ(W_XT Z + b_XT) for each thinking, ``(B, C_x)``."""
        holistic = torch.relu(self.squeeze(torch.cat([o.mean((2, 3)) for o in outputs], dim=1)))  # Z
        gates = torch.sigmoid(self.excite(holistic))
        # slices, not Tensor.split: torch 2.13's Inductor (CPU) back-propagates split-then-broadcast wrongly here
        # (tests/speed/test_speed_compile.py compares the compiled gradient with the eager one)
        starts = [sum(self.channels[:i]) for i in range(len(self.channels))]
        return [gates[:, a:a + c] for a, c in zip(starts, self.channels)]

    def forward(self, outputs: Sequence[torch.Tensor]) -> list[torch.Tensor]:
        return [o * g[:, :, None, None] for o, g in zip(outputs, self.gates(outputs))]
