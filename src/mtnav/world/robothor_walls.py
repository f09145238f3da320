"""RoboTHOR scenes with interior walls rebuilt from the cells known to be free in the apartment's variants.

``walls.wall_runs`` finds the walls in the union of the variants' known cells; this module checks them against
each variant's furniture (no doorway may close: ``walls.keep_doors``), adds them to the scene as ``Wall`` objects
(so movement and sight both respect them) and rebuilds the variant's cells: the free cells of the geometry with
the walls in place, plus the variant's own known cells, the 4-connected set holding most of those.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from mtnav.world.grid_cells import cell_set, components_4, from_lattice
from mtnav.world.reachability import free_cells
from mtnav.world.scene import Scene
from mtnav.world.walls import DEFAULT_WALL_RULES, WallRules, WallRun, keep_doors, lattice_of, wall_objects, wall_runs

WALLS_SOURCE_PREFIX = "reconstructed+walls:"


def _union(known: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.unique(np.concatenate([np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in known.values()]), axis=0)


def _bare_scene(name: str, union: np.ndarray) -> Scene:
    """The variant's objects with the floor drawn around the apartment's known cells (all variants)."""
    from mtnav.world.thor import _floor_from_cells, load_thor_scene

    scene = load_thor_scene(name, rebuild=False)
    scene.floor = _floor_from_cells(union)
    return scene


def rebuild_apartment_walls(known: Mapping[str, np.ndarray], rules: WallRules = DEFAULT_WALL_RULES) -> list[WallRun]:
    """The wall runs of one apartment from its variants' known-free cells ``{variant: (n, 2) x, z}``."""
    union = _union(known)
    runs = wall_runs(lattice_of(union), rules)
    if not runs:
        return []
    lat_known = {v: lattice_of(np.asarray(c).reshape(-1, 2)) for v, c in known.items()}
    candidates = {}
    for v in known:
        free = lattice_of(free_cells(_bare_scene(v, union)))
        candidates[v] = np.unique(np.concatenate([free.reshape(-1, 2), lat_known[v]]), axis=0)
    return keep_doors(runs, lat_known, candidates)


def with_walls(scene: Scene, runs: list[WallRun]) -> Scene:
    """``scene`` with ``Wall`` objects for the runs (its cells untouched)."""
    scene.objects = list(scene.objects) + wall_objects(runs)
    return scene


def robothor_scene_with_walls(name: str, runs: list[WallRun], known: Mapping[str, np.ndarray],
                              known_name: str) -> Scene:
    """RoboTHOR scene ``name`` with the apartment's walls and cells rebuilt with them (see the module docstring)."""
    union = _union(known)
    scene = with_walls(_bare_scene(name, union), runs)
    own = cell_set(np.asarray(known.get(name, np.zeros((0, 2)))).reshape(-1, 2))
    cand = cell_set(free_cells(scene)) | own
    comps = components_4(from_lattice(np.array(sorted(cand)))) if cand else []
    if not comps:
        raise ValueError(f"scene {name}: no free cells with the rebuilt walls")
    best = max(comps, key=lambda c: (len(cell_set(c) & own), len(c)))
    scene.reachable, scene.reachable_source = best, WALLS_SOURCE_PREFIX + known_name
    return scene


__all__ = ["rebuild_apartment_walls", "with_walls", "robothor_scene_with_walls", "WALLS_SOURCE_PREFIX"]
