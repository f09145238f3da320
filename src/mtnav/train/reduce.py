"""What the ranks of a distributed run agree on, in one place: counters summed, gradients averaged, a flag any rank
raised. Each is the identity in one process, so the trainer calls them unconditionally."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.distributed as dist
from torch import nn


def distributed() -> bool:
    return dist.is_available() and dist.is_initialized()


def sum_over_ranks(value: float, device: torch.device | str = "cpu") -> int:
    """``value`` summed over the ranks (a counter: steps, episodes), as an int."""
    if not distributed():
        return int(value)
    t = torch.tensor([float(value)], device=device)
    dist.all_reduce(t)
    return int(t.item())


def any_rank(flag: bool, device: torch.device | str = "cpu") -> bool:
    """Whether any rank raised ``flag`` (a stop, a non-finite loss), so that all ranks take the same branch instead
    of one waiting forever on the others' next all-reduce."""
    return sum_over_ranks(float(bool(flag)), device) > 0


def max_over_ranks(values: Sequence[float]) -> list[float]:
    """Each of ``values``, the largest any rank holds."""
    if not distributed():
        return [float(v) for v in values]
    t = torch.tensor([float(v) for v in values], dtype=torch.float64)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return [float(v) for v in t.tolist()]


def broadcast_module(module: nn.Module) -> None:
    """Every rank takes rank 0's parameters and buffers (where DDP would broadcast them at its start)."""
    with torch.no_grad():
        for tensor in [*module.parameters(), *module.buffers()]:
            dist.broadcast(tensor, src=0)


def average_gradients(params: Sequence[nn.Parameter], world: int) -> None:
    """The mean of the ranks' gradients, in one all-reduce of one flat buffer (what DDP does, for a kept graph:
    each rank's loss is the mean over its equal share of the environments, so this is the whole batch's)."""
    params = [p for p in params if p.requires_grad]
    for p in params:
        if p.grad is None:
            p.grad = torch.zeros_like(p)
    flat = torch.cat([p.grad.reshape(-1) for p in params])
    dist.all_reduce(flat)
    flat /= world
    offset = 0
    for p in params:
        n = p.numel()
        p.grad.copy_(flat[offset:offset + n].view_as(p))
        offset += n


__all__ = ["any_rank", "average_gradients", "broadcast_module", "distributed", "max_over_ranks", "sum_over_ranks"]
