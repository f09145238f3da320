"""The small dataset the test suite and ``mtnav bench`` build: four real iTHOR scenes, 1.5 s on one core."""

from __future__ import annotations

from pathlib import Path

from mtnav.offline.build import BuildOptions, build_dataset

# One scene of each split, two room types, small floors.
TEST_SCENES: tuple[str, ...] = ("FloorPlan1", "FloorPlan402", "FloorPlan21", "FloorPlan424")


def build_test_dataset(root: str | Path, seed: int = 0, episodes_per_scene: int = 20) -> Path:
    """Build the 4-scene dataset at ``root`` (train kitchen and bathroom, a val and a test scene); returns it.

    On reconstructed grids, so that it needs no network and never changes with what the cache holds."""
    build_dataset(root, BuildOptions(scenes=list(TEST_SCENES), seed=seed, episodes_per_scene=episodes_per_scene,
                                     workers=1, grids="reconstructed"))
    return Path(root)


__all__ = ["TEST_SCENES", "build_test_dataset"]
