"""The cell tape: each step's cell rows of the thinkings' cell inputs, and their gradients in one pass a rollout.

A thinking that applies only a linear map to the image declares what it maps the cell table to
(:mod:`mtnav.thinking.cells`); :class:`CellTape` gathers those rows for each step's cells into the observation
(``image_cells@<name>``), and, for a rollout whose graph is kept, makes them leaves: after the loss's backward,
:meth:`CellTape.backward` sums their gradients into the table's rows and back-propagates through the one
projection (one weight gradient a rollout instead of a dense table gradient per step).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from mtnav.thinking.cells import CellInput, cell_key, read


class CellTape:
    """The cell inputs of one rollout (or replay), read step by step; ``defer`` makes each step's rows leaves whose
    gradients :meth:`backward` pushes through the tables once."""

    def __init__(self, inputs: Mapping[str, CellInput], defer: bool) -> None:
        self.inputs = dict(inputs)
        self.defer = defer and torch.is_grad_enabled()
        self._kept: list[tuple[torch.Tensor, dict[str, torch.Tensor]]] = []

    def observe(self, cells: torch.Tensor) -> dict[str, torch.Tensor]:
        """The observation entries of a step with cells ``(B, 49)``."""
        out, leaves = {}, {}
        for name, inp in self.inputs.items():
            rows = read(inp, cells)
            if self.defer and inp.table.requires_grad and torch.is_grad_enabled():
                rows = leaves[name] = rows.detach().requires_grad_()
            out[cell_key(name)] = rows
        if leaves:
            self._kept.append((cells, leaves))
        return out

    def backward(self) -> None:
        """After the loss's backward: each table's gradient from every kept step, through its projection."""
        tables, grads = [], []
        for name, inp in self.inputs.items():
            parts = [(cells, leaves[name].grad) for cells, leaves in self._kept
                     if name in leaves and leaves[name].grad is not None]
            if not parts:
                continue
            idx = torch.cat([c.reshape(-1) for c, _ in parts])
            width = inp.table.shape[1]
            if inp.pooled:  # each of the 49 cells got 1/49 of the mean's gradient
                g = torch.cat([(d.float() / c.shape[1])[:, None, :].expand(-1, c.shape[1], -1).reshape(-1, width)
                               for c, d in parts])
            else:
                g = torch.cat([d.float().reshape(-1, width) for _, d in parts])
            grad = torch.zeros(inp.table.shape, dtype=torch.float32, device=g.device).index_add_(0, idx, g)
            tables.append(inp.table)
            grads.append(grad.to(inp.table.dtype))
        self._kept.clear()
        if tables:
            torch.autograd.backward(tables, grads)
