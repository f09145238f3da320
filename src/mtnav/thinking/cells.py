"""The image as cells: a thinking's linear map of the ResNet map, applied once to a table of cell features.

Why (issue #12): in the compact world a map is a gather, ``map[:, cell] = table[cells[cell]]`` (the vector env's
``cells=True`` hands out the 49 ``image_cells`` and the table instead of the 100 KB map). A thinking that applies
only a linear map to the image — the intuition's 1x1 convolution, the search's spatial mean — gives the same
numbers (to float rounding) when it maps the table once per weight update and each step gathers its cells' rows:
the rollout then never forms, stores or reads a map.

- An encoder reads the image through a reader that says how it reads it: :class:`ProjectedImage` (a pointwise
  linear map, the intuition's 1x1 convolution) or :class:`PooledImage` (the spatial mean, the search's). That is a
  fact of the model, and all a thinking writes; the model collects its readers' :meth:`cell_input` for whoever
  gives the maps as cells (:func:`cell_inputs`).
- Who gives them is the speed machinery's (:mod:`mtnav.speed.cell_tape`): it gathers the rows for each step's
  cells into the observation (``image_cells@<name>``), where the reader finds them, and, for a rollout whose graph
  is kept, defers their gradients to one pass through each projection.

A model reads a dense ``image`` as before, so a model trained on cells evaluates on dense maps and vice versa.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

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


class ProjectedImage:
    """The image read through a pointwise linear map ``project`` (weight ``(C, 512)``, bias ``(C,)``): ``read``
    gives the ``(B, C, 7, 7)`` map, from the dense image or from the cells' rows where the observation holds them.
    Not a module: the map's weights stay its encoder's (and its checkpoint keys with them)."""

    def __init__(self, name: str, project: nn.Module) -> None:
        self.name, self.project = name, project

    def read(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        rows = obs.get(cell_key(self.name))
        return self.project(obs["image"]) if rows is None else as_map(rows)

    def cell_input(self, table: torch.Tensor) -> CellInput:
        return CellInput(F.linear(table, self.project.weight, self.project.bias))


class PooledImage:
    """The image's spatial mean ``(B, 512)``: from the dense image, or the mean of the cells' rows."""

    def __init__(self, name: str) -> None:
        self.name = name

    def read(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        rows = obs.get(cell_key(self.name))
        return obs["image"].mean((2, 3)) if rows is None else rows

    def cell_input(self, table: torch.Tensor) -> CellInput:
        return CellInput(table, pooled=True)  # the mean of a linear map is the linear map of the mean


ImageReader = ProjectedImage | PooledImage


def cell_inputs(encoders: Iterable[nn.Module], table: torch.Tensor) -> dict[str, CellInput]:
    """What the encoders' image readers map the cell table ``(R, 512)`` to, by the current weights."""
    out: dict[str, CellInput] = {}
    for encoder in encoders:
        for reader in vars(encoder).values():
            if isinstance(reader, ImageReader):
                out[reader.name] = reader.cell_input(table)
    return out
