"""The image as cells: a thinking's linear map of the ResNet map, applied once to a table of cell features.

Why (issue #12): in the compact world a map is a gather, ``map[:, cell] = table[cells[cell]]`` (the vector env's
``cells=True`` hands out the 49 ``image_cells`` and the table instead of the 100 KB map). A thinking that applies
only a linear map to the image — the intuition's 1x1 convolution, the search's spatial mean — gives the same
numbers (to float rounding) when it maps the table once per weight update and each step gathers its cells' rows:
the rollout then never forms, stores or reads a map.

- An encoder's ``cell_inputs(table)`` says what it maps the table to (:class:`CellInput`, by the current weights).
- :class:`CellTape` gathers those rows for each step's cells into the observation (``image_cells@<name>``), and,
  for a rollout whose graph is kept, makes them leaves: after the loss's backward, :meth:`CellTape.backward` sums
  their gradients into the table's rows and back-propagates through the one projection (one weight gradient a
  rollout instead of a dense table gradient per step).

A model reads a dense ``image`` as before, so a model trained on cells evaluates on dense maps and vice versa.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from mtnav.contracts import GRID

CELLS = "image_cells"  # (B, 49) int64: each cell's row of the cell table


@dataclass(frozen=True)
class CellInput:
    """A table ``(R, C)`` of per-cell values; a step reads its cells' rows ``(B, 49, C)``, or with ``pooled`` their
    mean ``(B, C)`` (the mean of a linear map is the linear map of the mean)."""

    table: torch.Tensor
    pooled: bool = False


def cell_key(name: str) -> str:
    """The observation key of cell input ``name``."""
    return f"{CELLS}@{name}"


def as_map(rows: torch.Tensor) -> torch.Tensor:
    """``(B, 49, C)`` cell rows -> ``(B, C, 7, 7)``, channels-last (as the dense 1x1 convolution leaves it)."""
    return rows.view(rows.shape[0], GRID, GRID, -1).permute(0, 3, 1, 2)


def read(inp: CellInput, cells: torch.Tensor) -> torch.Tensor:
    """What one step reads of ``inp`` for its cells ``(B, 49)``."""
    if inp.pooled:
        return F.embedding_bag(cells, inp.table, mode="mean")
    return inp.table[cells]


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
