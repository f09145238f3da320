"""RoboTHOR scenes with interior walls rebuilt from the cells known to be free in the apartment's variants.

``walls.wall_runs`` finds the walls in the union of the variants' known cells; this module checks them against
each variant's furniture (no doorway may close: ``walls.keep_doors``), adds them to the scene as ``Wall`` objects
(so movement and sight both respect them) and rebuilds the variant's cells: the free cells of the geometry with
the walls in place, plus the variant's own known cells, the 4-connected set holding most of those.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from mtnav.errors import DataError
from mtnav.constants import AGENT_RADIUS, GRID_SIZE
from mtnav.world.grid_cells import cell_set, components_4, from_lattice
from mtnav.world.reachability import free_cells
from mtnav.world.scene import Scene
from mtnav.world.walls import DEFAULT_WALL_RULES, WallRules, WallRun, keep_doors, lattice_of, wall_objects, wall_runs

WALLS_SOURCE_PREFIX = "reconstructed+walls:"


def _union(known: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.unique(np.concatenate([np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in known.values()]), axis=0)


def floor_around(cells: np.ndarray) -> tuple[float, float, float, float]:
    """The floor rectangle of known cells: the wall is between AGENT_RADIUS and AGENT_RADIUS + GRID_SIZE beyond the
    outermost cell, so the extent is drawn half-way (as ``thor`` does for RoboTHOR cells from a file)."""
    margin = AGENT_RADIUS + GRID_SIZE / 2
    lo, hi = cells.min(axis=0) - margin, cells.max(axis=0) + margin
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def rebuild_walls(scenes: Mapping[str, Scene], known: Mapping[str, np.ndarray],
                  rules: WallRules = DEFAULT_WALL_RULES) -> list[WallRun]:
    """The wall runs of one apartment: ``scenes`` are its variants (objects; their cells are not used), ``known``
    their known-free cells ``{variant: (n, 2) x, z}`` (variants without scenes only add to the union)."""
    union = _union(known)
    runs = wall_runs(lattice_of(union), rules)
    if not runs:
        return []
    lat_known = {v: lattice_of(np.asarray(c).reshape(-1, 2)) for v, c in known.items() if v in scenes}
    candidates = {}
    for v in lat_known:
        free = lattice_of(free_cells(_floored(scenes[v], union)))
        candidates[v] = np.unique(np.concatenate([free.reshape(-1, 2), lat_known[v]]), axis=0)
    return keep_doors(runs, lat_known, candidates)


def _floored(scene: Scene, union: np.ndarray) -> Scene:
    """A copy of ``scene`` with the floor drawn around the apartment's known cells (RoboTHOR has no floor box)."""
    return replace(scene, floor=floor_around(union), objects=list(scene.objects), reachable=None)


def with_walls(scene: Scene, runs: list[WallRun]) -> Scene:
    """``scene`` with ``Wall`` objects for the runs (its cells untouched)."""
    scene.objects = list(scene.objects) + wall_objects(runs)
    return scene


def scene_with_walls(scene: Scene, runs: list[WallRun], known: Mapping[str, np.ndarray], known_name: str) -> Scene:
    """A copy of ``scene`` (one variant, ``known`` holding its cells under ``scene.name`` if any) with the walls and
    its cells rebuilt with them: free cells of the geometry plus its own known cells, the 4-connected set holding
    most of those (then the largest)."""
    out = with_walls(_floored(scene, _union(known)), runs)
    own = cell_set(np.asarray(known.get(scene.name, np.zeros((0, 2)))).reshape(-1, 2))
    cand = cell_set(free_cells(out)) | own
    comps = components_4(from_lattice(np.array(sorted(cand)))) if cand else []
    if not comps:
        raise DataError(f"scene {scene.name}: no free cells with the rebuilt walls")
    best = max(comps, key=lambda c: (len(cell_set(c) & own), len(c)))
    out.reachable, out.reachable_source = best, WALLS_SOURCE_PREFIX + known_name
    return out


def rebuild_apartment_walls(known: Mapping[str, np.ndarray], rules: WallRules = DEFAULT_WALL_RULES) -> list[WallRun]:
    """``rebuild_walls`` for a real RoboTHOR apartment: its variants' objects from procthor's metadata."""
    from mtnav.world.thor import load_thor_scene

    return rebuild_walls({v: load_thor_scene(v, rebuild=False) for v in known}, known, rules)


def robothor_scene_with_walls(name: str, runs: list[WallRun], known: Mapping[str, np.ndarray],
                              known_name: str) -> Scene:
    """``scene_with_walls`` for real RoboTHOR scene ``name``."""
    from mtnav.world.thor import load_thor_scene

    return scene_with_walls(load_thor_scene(name, rebuild=False), runs, known, known_name)


__all__ = ["WALLS_SOURCE_PREFIX", "floor_around", "rebuild_walls", "with_walls", "scene_with_walls",
           "rebuild_apartment_walls", "robothor_scene_with_walls"]
