"""Intuition thinking: act directly on the raw image features (paper, eq. 1: IT_o = ReLU(Conv(IT_i))).

A learnable pointwise (1x1) convolution from the frozen ResNet-18 layer-4 map (512 x 7 x 7) to
``intuition_channels`` (64 in the paper's family), then ReLU and dropout (the paper adds dropout after the
intuition, search and navigation thinkings). It has no meta-ability reward and no metric of its own: the
paper's baseline is this thinking alone, trained on the base reward.

With ``intuition_target=true`` the target code (one-hot, or the MT-ZS embedding) is tiled over the 7x7 map and
concatenated to the image channels before the convolution, as SAVN, HOZ and DOA feed their baselines the target
word embedding. It is computed as ``W_img x + W_tgt e`` (the 1x1 convolution of the concatenation, without
materialising the tiled map).

Given the map as cells (:mod:`mtnav.thinking.cells`), the convolution maps the cell table once per weight update
(its reader, :class:`~mtnav.thinking.cells.ProjectedImage`) and a step gathers its 49 cells' rows: the same numbers without the map.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from mtnav.contracts import GRID, IMAGE_CHANNELS, INTUITION
from mtnav.thinking import cells
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, register_thinking
from mtnav.thinking.dropout import FastDropout
from mtnav.thinking.targets import target_code, target_code_size, target_input

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig


class PointwiseConv(nn.Module):
    """A 1x1 convolution computed as one matmul over the flattened grid.

    Same parameters and result as ``nn.Conv2d(in, out, 1)``; on CPU the convolution path costs about 0.6 ms at
    batch 1 where the matmul costs under 0.1 ms, and the policy runs one batch-1 step per environment step.
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(out_channels, in_channels))
        self.bias = nn.Parameter(torch.empty(out_channels))
        reference = nn.Conv2d(in_channels, out_channels, 1)  # borrow nn.Conv2d's default initialisation
        with torch.no_grad():
            self.weight.copy_(reference.weight.view(out_channels, in_channels))
            self.bias.copy_(reference.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, in, H, W) -> (B, out, H, W)
        grid = x.permute(0, 2, 3, 1)  # (B, H, W, in)
        if grid.is_contiguous():
            # Channels-last input (the compact store's gather gives it): one (B*H*W, in) x (in, out) matmul, 1.8x
            # faster than B small ones in fp32 and 3-6x under bf16 autocast; the output stays channels-last,
            # which the fusion's cell-major concatenation reads without a copy.
            return F.linear(grid, self.weight, self.bias).permute(0, 3, 1, 2)
        b, _, h, w = x.shape
        out = torch.baddbmm(self.bias[None, :, None], self.weight.expand(b, -1, -1), x.reshape(b, -1, h * w))
        return out.view(b, -1, h, w)


class IntuitionEncoder(ThinkingEncoder):
    def __init__(self, channels: int, dropout: float, cfg: ModelConfig | None = None) -> None:
        super().__init__(channels)
        self.conv = PointwiseConv(IMAGE_CHANNELS, channels)
        self.image = cells.ProjectedImage(INTUITION.name, self.conv)
        self.cfg = cfg if cfg is not None and cfg.intuition_target else None
        # the target columns of the 1x1 convolution over [image; tiled target]
        self.target = nn.Linear(target_code_size(cfg), channels, bias=False) if self.cfg is not None else None
        self.dropout = FastDropout(dropout)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        x = self.image.read(obs)
        if self.target is not None:
            x = x + self.target(target_code(obs, self.cfg)).to(x.dtype)[:, :, None, None]
        return self.dropout(torch.relu(x))


@register_thinking
class Intuition(Thinking):
    spec = INTUITION

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        image = InputSpec("image", (IMAGE_CHANNELS, GRID, GRID))
        return (image, target_input(cfg)) if cfg.intuition_target else (image,)

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return IntuitionEncoder(cfg.intuition_channels, cfg.dropout, cfg)
