"""Synthetic batched observations in the env's layout (docs/architecture.md), for summaries, benchmarks and tests.

Values are plausible rather than real: random image features, a few detected objects with the target's row
flagged, poses on the 0.25 m grid at the field's rotations and horizons, and memories filled to ``fill`` of
their capacity (1.0 = full, the worst case for speed, though the cost is the same at any fill: the shapes are
fixed by the capacities). Added sensors (:mod:`mtnav.contracts.sensors`) are computed by their own functions
from a random step (random actions and moves, the batch's poses and step counts).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from mtnav.constants import GRID_SIZE, HORIZONS, NUM_CLASSES, ROTATIONS
from mtnav.contracts import (
    APPEARANCE_DIM, BOX_COLUMNS, CELL_WIDTH, CONFIDENCE_COLUMN, DEFAULT_HISTORY_CAPACITY, OBJECTS_SHAPE, OBSTACLE_CAPACITY,
    RESNET_SHAPE, TARGET_INDICATOR_COLUMN, TOMG_CAPACITY, NO_ACTION, StepView, added_sensors,
)
from mtnav.constants import NUM_ACTIONS


def _poses(n: int, shape: tuple[int, ...], g: torch.Generator) -> torch.Tensor:
    cells = torch.randint(-8, 9, (*shape, 2), generator=g).float() * GRID_SIZE
    rot = torch.tensor(ROTATIONS, dtype=torch.float32)[torch.randint(len(ROTATIONS), shape, generator=g)]
    hor = torch.tensor(HORIZONS, dtype=torch.float32)[torch.randint(len(HORIZONS), shape, generator=g)]
    return torch.cat((cells, rot[..., None], hor[..., None]), dim=-1)


def dummy_observation(
    batch_size: int,
    *,
    embedding_dim: int | None = None,
    target_embeddings: torch.Tensor | None = None,
    fill: float = 1.0,
    seed: int = 0,
    tomg_capacity: int = TOMG_CAPACITY,
    history_capacity: int = DEFAULT_HISTORY_CAPACITY,
    obstacle_capacity: int = OBSTACLE_CAPACITY,
    sensors: Sequence[str] = (),
) -> dict[str, torch.Tensor]:
    """A batch of every observation key; ``target_embedding`` too when ``embedding_dim`` is given, and the added
    ``sensors`` (a model's own: ``cfg.sensors()``).

    ``target_embeddings`` ``(22, E)``, when given, supplies each sample's target embedding from its class.
    """
    g = torch.Generator().manual_seed(seed)
    b = batch_size
    target = torch.randint(NUM_CLASSES, (b,), generator=g)
    objects = torch.zeros(b, *OBJECTS_SHAPE)
    detected = torch.rand(b, NUM_CLASSES, generator=g) < 0.3
    objects[..., :APPEARANCE_DIM] = torch.rand(b, NUM_CLASSES, APPEARANCE_DIM, generator=g) * detected[..., None]
    objects[..., BOX_COLUMNS] = torch.sort(torch.rand(b, NUM_CLASSES, 4, generator=g), dim=-1).values * detected[..., None]
    objects[..., CONFIDENCE_COLUMN] = torch.rand(b, NUM_CLASSES, generator=g) * detected
    objects[torch.arange(b), target, TARGET_INDICATOR_COLUMN] = 1.0

    def count(capacity: int) -> torch.Tensor:
        return torch.full((b,), int(round(fill * capacity)), dtype=torch.long)

    tomg = torch.cat((torch.rand(b, tomg_capacity, 5, generator=g), _poses(b, (b, tomg_capacity), g)), dim=-1)
    obs = {
        "image": torch.rand(b, *RESNET_SHAPE, generator=g),
        "objects": objects,
        "target": target,
        "pose": _poses(b, (b,), g),
        "last_action_success": torch.ones(b, 1),
        "tomg": tomg,
        "tomg_count": count(tomg_capacity),
        "history": _poses(b, (b, history_capacity), g),
        "history_count": count(history_capacity).clamp(min=1),
        "obstacles": torch.randint(-8, 9, (b, obstacle_capacity, CELL_WIDTH), generator=g).float() * GRID_SIZE,
        "obstacle_count": count(obstacle_capacity),
    }
    if target_embeddings is not None:
        obs["target_embedding"] = target_embeddings[target].float()
    elif embedding_dim is not None:
        obs["target_embedding"] = torch.randn(b, embedding_dim, generator=g)
    if sensors:
        step = StepView(action=torch.randint(NO_ACTION, NUM_ACTIONS, (b,), generator=g).numpy(),
                        moved=(torch.rand(b, generator=g) < 0.8).numpy(), pose=obs["pose"].numpy(),
                        steps=torch.randint(0, 30, (b,), generator=g).numpy())
        for s in added_sensors(sensors):
            obs[s.name] = torch.from_numpy(np.ascontiguousarray(s.observe(step), dtype=s.dtype))
    return obs
