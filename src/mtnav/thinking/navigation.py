"""Navigation thinking: go back to where the target was seen (paper, eqs. 3-5; TAMSA of DAT, Dang et al. 2023).

Input: the target-oriented memory graph ``tomg`` ``(B, D_n, 9)`` (box/300, confidence, x, z, rotation, horizon
at each sighting with confidence > 0.4; FIFO, rows ``[0:tomg_count]`` valid) and the current ``pose``.

1. Egocentric TOMG ``NT~`` ``(B, D_n, 11)``: box (4), confidence (1), position relative to the current pose
   (2, frame per ``egocentric_frame``), sin/cos of Δrotation and of Δhorizon (4).
2. ``H = sum_j TCN_j(NT~)``, ``H`` in R^{D_n x 1}: three temporal convolutions over the node sequence at
   different scales (kernel 1; kernel 3; kernel 3 dilated 2 — DAT's three scales), each Conv1d(11 -> c) + ReLU
   + Conv1d(c -> 1). The ReLU matters: a sum of linear convolutions would be a single convolution. The sum is
   normalised by a softmax over the valid nodes (``tamsa_norm=softmax``, our choice; the paper leaves it open),
   so ``H`` is an attention over sightings and the output's scale does not grow with the number of sightings;
   ``tamsa_norm=none`` keeps the raw sum (zero on padded nodes), the equation as written.
3. ``F_NT``: FC(11 -> ``navigation_channels``) + ReLU; the aggregate is ``H^T F_NT(NT~)``.
4. ``F_E(E)``: two FC layers on the target (one-hot, or its embedding in MT-ZS) ending in a sigmoid — the
   paper's "channel-wise activation vector which recalibrates channel-wise feature responses" is SE-Net's
   wording, and SE's gate is a sigmoid (DAT uses ReLU). ``NT_o = H^T F_NT(NT~) ⊙ F_E(E)``, then dropout,
   tiled over the 7x7 grid. An empty TOMG gives 0.

Padding invariance: padded nodes are zeroed before the convolutions (whose own padding is zeros too), so a
valid node's ``H`` never sees padding, and the softmax ignores padded nodes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from mtnav.contracts import NAVIGATION, TOMG_WIDTH
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, memory_inputs, register_thinking, tile
from mtnav.thinking.dropout import FastDropout
from mtnav.thinking.geometry import egocentric_xz, masked_softmax, relative_angles, valid_mask, zero_padding
from mtnav.thinking.targets import target_code, target_code_size, target_input

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig

EGOCENTRIC_FIELDS = 11
TCN_SCALES: tuple[tuple[int, int], ...] = ((1, 1), (3, 1), (3, 2))  # (kernel, dilation)
TCN_REACH = max(d * (k // 2) for k, d in TCN_SCALES)  # nodes a scale looks to either side


def egocentric_tomg(tomg: torch.Tensor, pose: torch.Tensor, frame: str = "translation") -> torch.Tensor:
    """``(B, D_n, 9)`` TOMG -> ``(B, D_n, 11)``: box, confidence, relative x, z, sin/cos Δrot, sin/cos Δhor."""
    return torch.cat(
        (tomg[..., :5], egocentric_xz(tomg[..., 5:7], pose, frame), relative_angles(tomg[..., 7:9], pose)),
        dim=-1,
    )


class TemporalScale(nn.Module):
    """One TCN_j: a convolution over the node sequence at one scale, to one score per node.

    Written as a window of the ``kernel`` taps ``dilation`` nodes apart and a Linear — a Conv1d, without the
    CPU convolution path's overhead, which dominates for 27 nodes.
    """

    def __init__(self, hidden: int, kernel: int, dilation: int) -> None:
        super().__init__()
        self.offsets = tuple(dilation * (i - kernel // 2) for i in range(kernel))
        self.taps = nn.Linear(kernel * EGOCENTRIC_FIELDS, hidden)
        self.score = nn.Linear(hidden, 1)

    def forward(self, padded: torch.Tensor) -> torch.Tensor:
        """``padded`` ``(B, D_n + 2 TCN_REACH, 11)``, zeros beyond both ends -> ``(B, D_n)`` scores."""
        length = padded.shape[1] - 2 * TCN_REACH
        window = torch.cat([padded[:, TCN_REACH + o : TCN_REACH + o + length] for o in self.offsets], dim=-1)
        return self.score(torch.relu(self.taps(window))).squeeze(-1)


class NavigationEncoder(ThinkingEncoder):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg.navigation_channels)
        self.cfg = cfg
        self.scales = nn.ModuleList(TemporalScale(cfg.navigation_tcn_channels, k, d) for k, d in TCN_SCALES)
        self.node_features = nn.Sequential(nn.Linear(EGOCENTRIC_FIELDS, cfg.navigation_channels), nn.ReLU())
        self.target_gate = nn.Sequential(
            nn.Linear(target_code_size(cfg), cfg.target_hidden), nn.ReLU(),
            nn.Linear(cfg.target_hidden, cfg.navigation_channels), nn.Sigmoid(),
        )
        self.dropout = FastDropout(cfg.dropout)

    def node_weights(self, nodes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``H`` ``(B, D_n)``: an attention over the valid sightings, or their raw scores (``tamsa_norm``)."""
        padded = F.pad(nodes, (0, 0, TCN_REACH, TCN_REACH))
        scores = sum(scale(padded) for scale in self.scales)
        if self.cfg.tamsa_norm == "none":
            return scores * mask.to(scores.dtype)
        return masked_softmax(scores, mask)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        tomg = obs["tomg"]
        mask = valid_mask(obs["tomg_count"], tomg.shape[1])
        nodes = zero_padding(egocentric_tomg(tomg, obs["pose"], self.cfg.egocentric_frame), mask)
        weights = self.node_weights(nodes, mask)  # (B, D_n)
        aggregate = (weights[..., None] * self.node_features(nodes)).sum(1)  # H^T F_NT(NT~)
        out = aggregate * self.target_gate(target_code(obs, self.cfg))
        return tile(self.dropout(out))


@register_thinking
class Navigation(Thinking):
    spec = NAVIGATION

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return (*memory_inputs("tomg", "tomg_count", "D_n", TOMG_WIDTH), target_input(cfg))

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return NavigationEncoder(cfg)
