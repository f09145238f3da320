"""Synthetic batched observations in the env's layout (docs/architecture.md), for summaries, benchmarks and tests.

Values are plausible rather than real: random image features, a few detected objects with the target's row
flagged, poses on the 0.25 m grid at the field's rotations and horizons, and memories filled to ``fill`` of
their capacity (1.0 = full, the worst case for speed, though the cost is the same at any fill: the shapes are
fixed by the capacities).
"""

from __future__ import annotations

import torch

from mtnav.constants import GRID_SIZE, HORIZONS, NUM_CLASSES, ROTATIONS
from mtnav.env.memory import DEFAULT_HISTORY_CAPACITY
from mtnav.thinking.search import CONFIDENCE_COLUMN, INDICATOR_COLUMN, OBJECT_DIM

TOMG_CAPACITY = 27
HISTORY_CAPACITY = DEFAULT_HISTORY_CAPACITY
OBSTACLE_CAPACITY = 32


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
    history_capacity: int = HISTORY_CAPACITY,
    obstacle_capacity: int = OBSTACLE_CAPACITY,
) -> dict[str, torch.Tensor]:
    """A batch of every observation key; ``target_embedding`` too when ``embedding_dim`` is given.

    ``target_embeddings`` ``(22, E)``, when given, supplies each sample's target embedding from its class.
    """
    g = torch.Generator().manual_seed(seed)
    b = batch_size
    target = torch.randint(NUM_CLASSES, (b,), generator=g)
    objects = torch.zeros(b, NUM_CLASSES, OBJECT_DIM)
    detected = torch.rand(b, NUM_CLASSES, generator=g) < 0.3
    objects[..., :256] = torch.rand(b, NUM_CLASSES, 256, generator=g) * detected[..., None]
    objects[..., 256:260] = torch.sort(torch.rand(b, NUM_CLASSES, 4, generator=g), dim=-1).values * detected[..., None]
    objects[..., CONFIDENCE_COLUMN] = torch.rand(b, NUM_CLASSES, generator=g) * detected
    objects[torch.arange(b), target, INDICATOR_COLUMN] = 1.0

    def count(capacity: int) -> torch.Tensor:
        return torch.full((b,), int(round(fill * capacity)), dtype=torch.long)

    tomg = torch.cat((torch.rand(b, tomg_capacity, 5, generator=g), _poses(b, (b, tomg_capacity), g)), dim=-1)
    obs = {
        "image": torch.rand(b, 512, 7, 7, generator=g),
        "objects": objects,
        "target": target,
        "pose": _poses(b, (b,), g),
        "last_action_success": torch.ones(b, 1),
        "tomg": tomg,
        "tomg_count": count(tomg_capacity),
        "history": _poses(b, (b, history_capacity), g),
        "history_count": count(history_capacity).clamp(min=1),
        "obstacles": torch.randint(-8, 9, (b, obstacle_capacity, 2), generator=g).float() * GRID_SIZE,
        "obstacle_count": count(obstacle_capacity),
    }
    if target_embeddings is not None:
        obs["target_embedding"] = target_embeddings[target].float()
    elif embedding_dim is not None:
        obs["target_embedding"] = torch.randn(b, embedding_dim, generator=g)
    return obs
