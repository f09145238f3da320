"""Dropout whose mask costs a seventh of ``nn.Dropout``'s on a CPU (the intuition, search and navigation thinkings
drop out their outputs at every step, paper "Implementation details").

ATen's CPU ``bernoulli_`` draws one Mersenne-Twister double per unit: about 12 ns a unit, 1.25 ms for the
paper-size intuition map at batch 32, more than its 512 -> 64 convolution under bf16. Here the mask comes from
64-bit words of the same generator (``random_``), 16 bits a unit: a unit is kept when its 16 bits, read as a
number in 0..65535, are at least ``round(p * 65536)``, so the drop rate is ``p`` to within 1/131072 and kept units
are scaled by the exact inverse of the keep rate. Same distribution and expectation as ``nn.Dropout``, other
draws (the masks differ), still seeded by ``torch.manual_seed`` and saved with its state, so runs and resumes
stay reproducible. Under ``torch.compile`` (Inductor draws its own fused masks) and off the CPU it is
``F.dropout``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

_LEVELS = 1 << 16


class FastDropout(nn.Module):
    def __init__(self, p: float) -> None:
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout rate must be in [0, 1), got {p}")
        self.p = float(p)
        self.threshold = round(self.p * _LEVELS)  # units whose 16 bits (0..65535) fall below it are dropped
        self.scale = _LEVELS / (_LEVELS - self.threshold)

    def extra_repr(self) -> str:
        return f"p={self.p}"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.threshold == 0:
            return x
        if x.device.type != "cpu" or torch.compiler.is_compiling() or not _dense(x):
            return F.dropout(x, self.p, training=True)
        return x * self.mask(x)

    def mask(self, x: torch.Tensor) -> torch.Tensor:
        """``scale`` where a unit is kept, 0 where dropped; in ``x``'s shape, memory order and dtype."""
        n = x.numel()
        words = torch.empty((n + 3) // 4, dtype=torch.int64).random_(-(2**63), 2**63 - 1)
        bits = words.view(torch.int16)[:n].as_strided(x.shape, x.stride())  # -32768..32767, uniform
        # bits + 32768 >= threshold  <=>  clamp(bits - (threshold - 32769), 0, 1) == 1 (integers, exact in fp32)
        keep = bits.float().sub_(self.threshold - (_LEVELS // 2) - 1).clamp_(0.0, 1.0)
        return keep.mul_(self.scale).to(x.dtype)


def _dense(x: torch.Tensor) -> bool:
    """True when ``x``'s elements fill its storage span without gaps or overlaps (C order or channels-last)."""
    return x.is_contiguous() or (x.dim() == 4 and x.is_contiguous(memory_format=torch.channels_last))
