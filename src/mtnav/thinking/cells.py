"""The image as cells: a thinking's linear map of the ResNet map, applied once to a table of cell features.

Why (issue #12): in the compact world a map is a gather, ``map[:, cell] = table[cells[cell]]`` (the vector env's
``cells=True`` hands out the 49 ``image_cells`` and the table instead of the 100 KB map). A thinking that applies
only a linear map to the image — the intuition's 1x1 convolution, the search's spatial mean — gives the same
numbers (to float rounding) when it maps the table once per weight update and each step gathers its cells' rows:
the rollout then never forms, stores or reads a map.

- An encoder's ``cell_inputs(table)`` says what it maps the table to (:class:`CellInput`, by the current weights),
  and its forward reads its rows from the observation (``image_cells@<name>``) where they are given. That is all a
  thinking knows of it.
- Who gives them is the speed machinery's (:mod:`mtnav.speed.cell_tape`): it gathers the rows for each step's
  cells and, for a rollout whose graph is kept, defers their gradients to one pass through each projection.

A model reads a dense ``image`` as before, so a model trained on cells evaluates on dense maps and vice versa.
"""

from __future__ import annotations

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
