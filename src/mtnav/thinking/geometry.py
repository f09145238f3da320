"""Egocentric and polar transforms of remembered poses, and reductions over the valid slots of a memory.

Decisions (MoveAhead, RotateLeft, ...) are relative to the agent's current state, so every memory is re-centred
on the current ``pose`` before it is encoded (paper, "Navigation Thinking"). Conventions are AI2-THOR's: a
rotation of 0 deg faces +z, 90 deg faces +x.

Frames (``egocentric_frame`` in the model config):

- ``"translation"`` (default): the paper's equation 3 literally, ``(x_i, z_i) - (x_c, z_c)`` in world axes; the
  heading enters only through sin/cos of Δrotation.
- ``"heading"``: translate to the current position *and* rotate into the current heading, so that ``z`` is
  metres ahead and ``x`` metres to the right (this project's earlier default): "the target is to the right" then
  means the same at every heading, and the polar bearing of the exploration thinking says which way to turn. At
  heading 0 the two frames coincide.

Memories are fixed-capacity arrays with a count (valid rows ``[0:count]``); padded rows never change a result:
they are zeroed before use and excluded from every mean or softmax.
"""

from __future__ import annotations

import math

import torch

FRAMES: tuple[str, ...] = ("heading", "translation")


def valid_mask(count: torch.Tensor, capacity: int) -> torch.Tensor:
    """``(B,)`` counts -> ``(B, capacity)`` bool, True on the valid (filled) slots."""
    count = count.reshape(-1).to(torch.long).clamp(0, capacity)
    return torch.arange(capacity, device=count.device)[None, :] < count[:, None]


def zero_padding(rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Rows ``(B, N, F)`` with the invalid ones set to 0 (even NaN padding cannot leak through)."""
    return torch.where(mask[..., None], rows, torch.zeros((), dtype=rows.dtype, device=rows.device))


def egocentric_xz(points: torch.Tensor, pose: torch.Tensor, frame: str = "translation") -> torch.Tensor:
    """Positions ``(B, N, 2)`` (x, z) relative to ``pose`` ``(B, 4)``; see the module doc for the frames."""
    d = points - pose[:, None, :2]
    if frame == "translation":
        return d
    if frame != "heading":
        raise ValueError(f"unknown egocentric_frame {frame!r}; choose one of {FRAMES}")
    theta = torch.deg2rad(pose[:, 2])[:, None]
    s, c = torch.sin(theta), torch.cos(theta)
    dx, dz = d[..., 0], d[..., 1]
    right = dx * c - dz * s
    ahead = dx * s + dz * c
    return torch.stack((right, ahead), dim=-1)


def relative_angles(rotation_horizon: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """``(B, N, 2)`` rotation and horizon (deg) -> ``(B, N, 4)``: sin, cos of Δrotation, then of Δhorizon.

    sin/cos keep angles in [-1, 1], the order of magnitude of the metre coordinates (paper, eq. 3).
    """
    delta = torch.deg2rad(rotation_horizon - pose[:, None, 2:4])
    rot, hor = delta[..., 0], delta[..., 1]
    return torch.stack((torch.sin(rot), torch.cos(rot), torch.sin(hor), torch.cos(hor)), dim=-1)


def polar(xz: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Egocentric ``(B, N, 2)`` (x right, z ahead) -> ``(B, N, 3)``: distance r, sin φ, cos φ.

    φ is the bearing from straight ahead towards the right; (sin φ, cos φ) replaces φ itself so that the
    bearing has no jump at ±180 deg. At r = 0 the bearing is undefined and both are 0.
    """
    r = torch.sqrt((xz * xz).sum(-1))
    safe = torch.where(r > eps, r, torch.ones_like(r))
    far = (r > eps).to(xz.dtype)
    return torch.stack((r, xz[..., 0] / safe * far, xz[..., 1] / safe * far), dim=-1)


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``(B, N, C)`` over the valid rows of ``mask`` ``(B, N)``; 0 for an empty memory."""
    weights = mask.to(values.dtype)
    total = (values * weights[..., None]).sum(1)
    return total / weights.sum(1, keepdim=True).clamp(min=1.0)


def masked_softmax(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Softmax of ``(B, N)`` over the valid slots only; all-zero weights for an empty memory."""
    filled = logits.masked_fill(~mask, -math.inf)
    top = filled.amax(-1, keepdim=True)
    top = torch.where(torch.isfinite(top), top, torch.zeros_like(top))
    e = torch.exp(filled - top) * mask.to(logits.dtype)
    return e / e.sum(-1, keepdim=True).clamp(min=torch.finfo(logits.dtype).tiny)
