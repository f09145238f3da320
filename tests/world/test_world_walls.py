"""Interior walls rebuilt from known-free cells, on a synthetic apartment whose walls the test knows."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from mtnav.perception.noise import NoiseModel
from mtnav.perception.perceive import perceive
from mtnav.world.grid_cells import cell_set
from mtnav.world.reachability import reconstruct_reachable
from mtnav.world.robothor_walls import floor_around, rebuild_walls, scene_with_walls
from mtnav.world.scene import Scene, SceneObject
from mtnav.world.walls import WALL_TYPE, WallRun, keep_doors, sandwiched, wall_runs

# An 8 x 4 m apartment of three rooms in a row: walls at x = 3.0 (doorway z 1.5-2.5) and x = 5.5 (z 2.0-3.0),
# 0.08 m thick. Lattice cells are x, z multiples of 0.25; a cell is free 0.2 m from every wall and piece of furniture.
WALLS = [(3.0, 0.0, 1.5), (3.0, 2.5, 4.0), (5.5, 0.0, 2.0), (5.5, 3.0, 4.0)]  # x, z from, z to
HALF = 0.04
DOORS = {(12, 7), (12, 8), (12, 9), (22, 9), (22, 10), (22, 11)}  # lattice cells in the two doorways


def wall_boxes() -> list[tuple[float, float, float, float]]:
    return [(x - HALF, z0, x + HALF, z1) for x, z0, z1 in WALLS]


def obj(oid: str, kind: str, x0: float, z0: float, x1: float, z1: float, top: float = 0.8) -> SceneObject:
    return SceneObject(oid, kind, ((x0 + x1) / 2, top / 2, (z0 + z1) / 2), (x1 - x0, top, z1 - z0))


def dist(p: tuple[float, float], r: tuple[float, float, float, float]) -> float:
    dx = max(r[0] - p[0], 0.0, p[0] - r[2])
    dz = max(r[1] - p[1], 0.0, p[1] - r[3])
    return float(np.hypot(dx, dz))


def paintings() -> list[SceneObject]:
    """Wall-mounted things on the outer walls (they never block; they bound the layout, as in RoboTHOR)."""
    return [obj("Painting|w", "Painting", 0.0, 1.6, 0.02, 2.4, 2.0), obj("Painting|e", "Painting", 7.98, 1.6, 8.0, 2.4, 2.0),
            obj("Painting|s", "Painting", 3.6, 0.0, 4.4, 0.02, 2.0), obj("Painting|n", "Painting", 3.6, 3.98, 4.4, 4.0, 2.0)]


def variant(k: int) -> tuple[Scene, set[tuple[int, int]]]:
    """Variant k: one piece of furniture somewhere away from the doors, and its true free cells."""
    rng = np.random.default_rng(k)
    room = [(0.3, 2.2), (3.5, 4.8), (6.2, 7.4)][k % 3]
    x0, z0 = rng.uniform(*room), rng.uniform(0.3, 3.1) if k % 3 != 1 else rng.uniform(0.3, 0.7)
    table = obj(f"Dresser|{k}", "Dresser", x0, z0, x0 + 0.5, z0 + 0.5)
    scene = Scene(name=f"Apt_{k + 1}", room_type="apartment", floor=(0.0, 0.0, 8.0, 4.0),
                  objects=paintings() + [table], source="thor")
    blockers = wall_boxes() + [(table.lo[0], table.lo[2], table.hi[0], table.hi[2])]
    free = {(i, j) for i in range(1, 32) for j in range(1, 16)
            if all(dist((i * 0.25, j * 0.25), b) >= 0.2 - 1e-9 for b in blockers)}
    return scene, free


def on_true_walls(cells: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """Cells of ``cells`` the real walls block (closer than the agent's radius)."""
    return {c for c in cells if any(dist((c[0] * 0.25, c[1] * 0.25), b) < 0.2 - 1e-9 for b in wall_boxes())}


def bfs(cells: set[tuple[int, int]], a: tuple[int, int], b: tuple[int, int]) -> float:
    seen, queue = {a: 0}, deque([a])
    while queue:
        c = queue.popleft()
        if c == b:
            return seen[c]
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (c[0] + d[0], c[1] + d[1])
            if n in cells and n not in seen:
                seen[n] = seen[c] + 1
                queue.append(n)
    return float("inf")


@pytest.fixture(scope="module")
def apartment():
    rng = np.random.default_rng(7)
    scenes, truth, known = {}, {}, {}
    for k in range(5):
        scene, free = variant(k)
        scenes[scene.name], truth[scene.name] = scene, free
        kept = sorted(c for c in free if rng.random() < 0.75)  # a lower bound: three cells in four were seen
        known[scene.name] = np.array(kept, dtype=np.float64) * 0.25
    return scenes, truth, known


def test_without_walls_the_rebuild_walks_through_them(apartment):
    scenes, truth, known = apartment
    scene = scenes["Apt_1"]
    scene.floor = floor_around(np.concatenate(list(known.values())))
    cells = cell_set(reconstruct_reachable(scene))
    assert len(on_true_walls(cells)) >= 20  # the baseline this module fixes


def test_rebuilt_walls_block_every_wall_cell_and_keep_both_doorways(apartment):
    scenes, truth, known = apartment
    runs = rebuild_walls(scenes, known)
    assert runs and all(r.axis == 1 and r.line in (12, 22) for r in runs)  # both walls, nothing in the rooms
    for name, scene in scenes.items():
        built = scene_with_walls(scene, runs, known, "test")
        cells = cell_set(built.reachable)
        assert on_true_walls(cells) == set(), name
        assert cell_set(known[name]) <= cells  # every known cell kept: recall 1 against the lower bound
        assert DOORS & truth[name] <= cells  # the doorways stay open
        assert built.reachable_source == "reconstructed+walls:test"
        assert sum(o.object_type == WALL_TYPE for o in built.objects) == len(runs)
        # No path is shorter than the true one: from the west room to the east room through both doors.
        a, b = (4, 2), (28, 2)
        assert bfs(cells, a, b) == bfs(truth[name], a, b) < float("inf")


def test_held_out_variant_is_walled_by_the_others(apartment):
    scenes, truth, known = apartment
    others = {v: c for v, c in known.items() if v != "Apt_3"}
    runs = rebuild_walls({v: scenes[v] for v in others}, others)
    built = scene_with_walls(scenes["Apt_3"], runs, others, "test")
    cells = cell_set(built.reachable)
    assert on_true_walls(cells) == set()
    recall = len(cell_set(known["Apt_3"]) & cells) / len(known["Apt_3"])
    assert recall > 0.97  # its own cells were never given; all but those under misread furniture come back


def test_walls_hide_what_is_behind_them(apartment):
    scenes, truth, known = apartment
    runs = rebuild_walls(scenes, known)
    tv = obj("Television|x", "Television", 3.3, 0.8, 3.5, 1.2, 1.2)  # just east of the wall at x = 3.0
    pose = np.array([[2.5, 1.0, 90.0, 0.0]])  # west of the wall, looking east: under 1.5 m from the screen

    def seen(scene: Scene) -> bool:
        scene.objects = scene.objects + [tv]
        scene.reachable = np.unique(np.concatenate([known["Apt_1"], pose[:, :2]]), axis=0)
        p = perceive(scene, pose, NoiseModel(), 0)
        return bool(p.visible[0, len(scene.objects) - 1])

    bare = scenes["Apt_1"]
    bare = Scene(name=bare.name, room_type=bare.room_type, floor=floor_around(known["Apt_1"]),
                 objects=list(bare.objects), source="thor")
    assert seen(bare)
    walled = scene_with_walls(scenes["Apt_1"], runs, known, "test")
    assert not seen(walled)


def test_sandwiched_cells_are_gaps_of_one_or_two_between_known_cells():
    known = np.zeros((5, 7), dtype=bool)
    known[:, [0, 1, 3, 6]] = True  # gaps in z: column 2 (one wide) and 4-5 (two wide)
    got = sandwiched(known, axis=1, max_thickness=2)
    assert got[:, 2].all() and got[:, 4].all() and got[:, 5].all() and not got[:, [0, 1, 3, 6]].any()
    assert not sandwiched(known, axis=1, max_thickness=1)[:, 4:6].any()


def test_short_lines_are_floor_and_long_ones_walls():
    # Known cells left (i <= 3) and right (i >= 5) of column 4, for rows 0..9; column 4 is known at rows 0..2.
    ij = [(i, j) for i in range(0, 9) for j in range(10) if i != 4 or j <= 2]
    runs = wall_runs(np.array(ij))
    assert [(r.axis, r.line, r.lo, r.hi) for r in runs if r.core] == [(1, 4, 3, 9)]
    # Only three unknown cells in a row: not a wall.
    ij = [(i, j) for i in range(0, 9) for j in range(10) if i != 4 or j <= 6]
    assert wall_runs(np.array(ij)) == []


def test_a_wall_that_would_cut_known_cells_apart_is_dropped():
    ij = np.array([(i, j) for i in range(9) for j in range(10) if i != 4])
    closing = WallRun(1, 4, 0, 9)  # the whole column: the two halves' known cells could never meet
    door = [WallRun(1, 4, 0, 3), WallRun(1, 4, 7, 9)]  # leaves rows 4-6 open
    cand = {"v": np.array([(i, j) for i in range(9) for j in range(10)])}
    assert keep_doors(door, {"v": ij}, cand) == door
    assert keep_doors([closing] + door, {"v": ij}, cand) == door
