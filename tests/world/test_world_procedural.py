"""Procedural scenes: seeded, independent of n, connected, stocked with targets, physically consistent."""

from __future__ import annotations

import json
import re
from collections import deque

import numpy as np
import pytest

from mtnav.constants import GRID_SIZE, TARGET_CLASSES, procedural_scene, room_type_of
from mtnav.world.procedural import DEFAULT_ROOM_TYPES, generate_scene, generate_scenes, split_rooms
from mtnav.world.procedural_stats import layout_stats
from mtnav.world.reachability import free_cells, reconstruct_reachable
from mtnav.world.scene import Scene

SEED = 11
PER_TYPE = 4
OBJECT_ID = re.compile(r"^[A-Za-z]+\|[+-]\d\d\.\d\d\|[+-]\d\d\.\d\d\|[+-]\d\d\.\d\d(\|SinkBasin)?$")


@pytest.fixture(scope="module")
def scenes() -> list[Scene]:
    return generate_scenes(PER_TYPE, SEED)


def bfs_connected(cells: np.ndarray) -> bool:
    """Every cell reachable from the first by steps of one grid cell along x or z (written here, not imported)."""
    keys = {(int(round(x / GRID_SIZE)), int(round(z / GRID_SIZE))) for x, z in cells}
    start = next(iter(keys))
    seen, queue = {start}, deque([start])
    while queue:
        i, j = queue.popleft()
        for nb in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if nb in keys and nb not in seen:
                seen.add(nb)
                queue.append(nb)
    return len(seen) == len(keys)


def floor_id(scene: Scene) -> str:
    return next(o.object_id for o in scene.objects if o.object_type == "Floor")


def test_names_order_and_types(scenes):
    assert len(scenes) == PER_TYPE * len(DEFAULT_ROOM_TYPES)
    expected = [procedural_scene(rt, SEED, i) for rt in DEFAULT_ROOM_TYPES for i in range(PER_TYPE)]
    assert [s.name for s in scenes] == expected
    for s in scenes:
        assert s.room_type == room_type_of(s.name) and s.source == "procedural"
        assert s.reachable_source == "generated"


def test_same_seed_same_scenes_and_independent_of_n(scenes):
    again = generate_scenes(2, SEED, room_types=("kitchen", "apartment"))
    by_name = {s.name: s for s in scenes}
    for s in again:
        assert json.dumps(s.to_json()) == json.dumps(by_name[s.name].to_json())
    single = generate_scene("bedroom", SEED, 3)
    assert json.dumps(single.to_json()) == json.dumps(by_name[single.name].to_json())
    other = generate_scene("bedroom", SEED + 1, 3)
    assert json.dumps(other.to_json()) != json.dumps(single.to_json())


def test_reachable_cells_are_connected_and_on_the_lattice(scenes):
    for s in scenes:
        assert len(s.reachable) >= 12, s.name
        assert np.allclose(s.reachable / GRID_SIZE, np.round(s.reachable / GRID_SIZE)), s.name
        assert bfs_connected(s.reachable), s.name
        np.testing.assert_array_equal(s.reachable, reconstruct_reachable(s))
        assert len(free_cells(s)) == len(s.reachable), s.name  # no free pocket walled off by furniture


def test_every_scene_has_several_targets(scenes):
    for s in scenes:
        present = {o.object_type for o in s.objects} & set(TARGET_CLASSES)
        assert len(present) >= 3, (s.name, present)
        if s.room_type == "kitchen":
            assert {"Fridge", "Sink", "StoveBurner", "Microwave", "Toaster"} <= present, s.name
        if s.room_type == "bathroom":
            assert {"Sink", "GarbageCan", "LightSwitch"} <= present, s.name
        if s.room_type == "apartment":
            assert {"Television", "Laptop", "GarbageCan"} <= present, s.name


def test_ids_unique_and_in_thor_form(scenes):
    for s in scenes:
        ids = [o.object_id for o in s.objects]
        assert len(ids) == len(set(ids)), s.name
        for o in s.objects:
            assert OBJECT_ID.match(o.object_id), o.object_id
            assert o.object_id.split("|")[0] == ("Sink" if o.object_type == "SinkBasin" else o.object_type)


def test_parents_exist_are_receptacles_and_hold_the_child(scenes):
    for s in scenes:
        by_id = s.object_by_id()
        for o in s.objects:
            if o.parent is None:
                continue
            rec = by_id[o.parent]  # KeyError = a dangling parent
            assert rec.receptacle, (s.name, o.object_id, rec.object_id)
            c = np.asarray(o.center)
            half = np.asarray(o.size) / 2
            assert rec.lo[0] - half[0] - 1e-6 <= c[0] <= rec.hi[0] + half[0] + 1e-6, o.object_id
            assert rec.lo[2] - half[2] - 1e-6 <= c[2] <= rec.hi[2] + half[2] + 1e-6, o.object_id


def test_all_objects_inside_the_floor(scenes):
    for s in scenes:
        x0, z0, x1, z1 = s.floor
        for o in s.objects:
            assert x0 - 1e-6 <= o.lo[0] and o.hi[0] <= x1 + 1e-6, (s.name, o.object_id)
            assert z0 - 1e-6 <= o.lo[2] and o.hi[2] <= z1 + 1e-6, (s.name, o.object_id)
            assert o.lo[1] >= -0.1 - 1e-6, o.object_id


def test_floor_furniture_does_not_overlap(scenes):
    for s in scenes:
        fid = floor_id(s)
        boxes = [(o.object_id, o.lo, o.hi) for o in s.objects if o.parent == fid]
        assert boxes, s.name
        for i, (a, alo, ahi) in enumerate(boxes):
            for b, blo, bhi in boxes[i + 1:]:
                apart = (ahi[0] <= blo[0] + 1e-9 or bhi[0] <= alo[0] + 1e-9
                         or ahi[2] <= blo[2] + 1e-9 or bhi[2] <= alo[2] + 1e-9)
                assert apart, (s.name, a, b)


def test_stove_burners_sit_apart_on_a_counter(scenes):
    for s in (s for s in scenes if s.room_type == "kitchen"):
        counters = [o for o in s.objects if o.object_type == "CounterTop"]
        burners = [o for o in s.objects if o.object_type == "StoveBurner"]
        assert burners, s.name
        for b in burners:
            assert any(c.lo[0] - 1e-6 <= b.lo[0] and b.hi[0] <= c.hi[0] + 1e-6 and c.lo[2] - 1e-6 <= b.lo[2]
                       and b.hi[2] <= c.hi[2] + 1e-6 and abs(b.lo[1] - c.hi[1]) < 1e-6 for c in counters), b.object_id
        for i, a in enumerate(burners):
            for b in burners[i + 1:]:
                assert not (np.all(a.lo[[0, 2]] < b.hi[[0, 2]]) and np.all(b.lo[[0, 2]] < a.hi[[0, 2]])), s.name


def test_furniture_mostly_stands_against_walls(scenes):
    for rt in DEFAULT_ROOM_TYPES:
        near = total = 0
        for s in (s for s in scenes if s.room_type == rt):
            fid = floor_id(s)
            for o in (o for o in s.objects if o.parent == fid):
                total += 1
                gaps = [min(o.lo[0] - r[0], r[2] - o.hi[0], o.lo[2] - r[1], r[3] - o.hi[2]) for r in s.rooms
                        if r[0] - 1e-6 <= o.lo[0] and o.hi[0] <= r[2] + 1e-6
                        and r[1] - 1e-6 <= o.lo[2] and o.hi[2] <= r[3] + 1e-6]
                near += bool(gaps) and min(gaps) <= 0.11
        assert near / total >= 0.5, (rt, near, total)


def test_apartments_are_tiled_rooms_with_walls():
    stats = layout_stats()
    for i in range(PER_TYPE):
        s = generate_scene("apartment", SEED, i)
        assert 2 <= len(s.rooms) <= 5
        x0, z0, x1, z1 = s.floor
        area = sum((r[2] - r[0]) * (r[3] - r[1]) for r in s.rooms)
        assert area == pytest.approx((x1 - x0) * (z1 - z0))  # the rooms tile the footprint
        assert any(o.object_type == "Wall" for o in s.objects)
        for r in s.rooms:  # every room has reachable cells: doorways join them all
            inside = (s.reachable[:, 0] > r[0]) & (s.reachable[:, 0] < r[2]) \
                & (s.reachable[:, 1] > r[1]) & (s.reachable[:, 1] < r[3])
            assert inside.any(), (s.name, r)
    assert len(stats.rooms["apartment"].extents) == 75


def test_split_rooms_respects_the_minimum_side():
    rng = np.random.default_rng(0)
    rooms = split_rooms((0.0, 0.0, 9.0, 4.0), 5, rng)
    assert 2 <= len(rooms) <= 5
    assert all(min(r[2] - r[0], r[3] - r[1]) >= 1.75 for r in rooms)
    assert sum((r[2] - r[0]) * (r[3] - r[1]) for r in rooms) == pytest.approx(36.0)


def test_sizes_follow_the_real_rooms(scenes):
    stats = layout_stats()
    for rt in ("kitchen", "bathroom"):
        real = stats.rooms[rt].extents.prod(axis=1)
        for s in (s for s in scenes if s.room_type == rt):
            x0, z0, x1, z1 = s.floor
            assert real.min() * 0.8 <= (x1 - x0) * (z1 - z0) <= real.max() * 1.22, s.name


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown room type 'garage'"):
        generate_scenes(1, 0, room_types=("garage",))
    with pytest.raises(ValueError, match="non-negative integer"):
        generate_scenes(-1, 0)
    with pytest.raises(ValueError, match="seed must be"):
        generate_scene("kitchen", -3, 0)
