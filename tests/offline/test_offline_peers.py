"""A dataset laid out exactly as the peers lay theirs (written here with networkx and h5py by their conventions,
not by our writers), with a real released val pickle, read by OfflineDataset and checked."""

from __future__ import annotations

import json
import shutil

import h5py
import networkx as nx
import numpy as np
import pytest

from mtnav.constants import CLASS_INDEX, TARGET_CLASSES
from mtnav.offline.check import check_dataset
from mtnav.offline.episodes import SNAP_LIMIT_M
from mtnav.offline.graph import build_state_space
from mtnav.offline.keys import parse_key
from mtnav.offline.reader import OfflineDataset
from mtnav.offline.unpickler import load_pickle

SCENES = ("FloorPlan21", "FloorPlan23", "FloorPlan25", "FloorPlan27", "FloorPlan29")
N_CELLS = 8
_DELTA = {0: (0, 1), 45: (1, 1), 90: (1, 0), 135: (1, -1), 180: (0, -1), 225: (-1, -1), 270: (-1, 0), 315: (-1, 1)}


def peer_edges(cells: list[tuple[float, float]]) -> tuple[list[str], list[tuple[str, str]]]:
    """States and edges by the protocol's words (peers.md §2), written independently of offline/graph.py."""
    grid = {(round(x * 4), round(z * 4)) for x, z in cells}
    key = lambda i, j, r, h: f"{i / 4:.2f}|{j / 4:.2f}|{r}|{h}"  # noqa: E731
    nodes, edges = [], []
    for i, j in sorted(grid):
        for r in range(0, 360, 45):
            for h in (0, 30):
                s = key(i, j, r, h)
                nodes.append(s)
                edges += [(s, key(i, j, (r - 45) % 360, h)), (s, key(i, j, (r + 45) % 360, h))]
                edges.append((s, key(i, j, r, 30 - h)))
                di, dj = _DELTA[r]
                if (i + di, j + dj) in grid and (di == 0 or dj == 0 or (i + di, j) in grid or (i, j + dj) in grid):
                    edges.append((s, key(i + di, j + dj, r, h)))
    return nodes, edges


def write_peer_scene(folder, cells, object_ids, rng, use_metadata=False, edges_key="links"):
    """graph.json, grid.json, the visibility map (or metadata.json), optimal_action.json, dense HDF5."""
    folder.mkdir(parents=True)
    nodes, edges = peer_edges(cells)
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from(edges)
    (folder / "graph.json").write_text(json.dumps(nx.node_link_data(g, edges=edges_key)))
    (folder / "grid.json").write_text(json.dumps([{"x": x, "y": 0.9009995, "z": z} for x, z in cells]))
    visible = {o: [k for n, k in enumerate(nodes) if (n + 3 * j) % 11 == 0] for j, o in enumerate(object_ids)}
    if use_metadata:
        meta = {k: {"objects": [{"objectId": o, "visible": k in visible[o]} for o in object_ids]} for k in nodes}
        (folder / "metadata.json").write_text(json.dumps(meta))
    else:
        (folder / "visible_object_map_1.5.json").write_text(json.dumps(visible))
    # optimal actions as a peer computes them: networkx shortest paths to the nearest visible state
    rev = g.reverse()
    names = ["MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown"]
    opt: dict[str, dict[str, int]] = {k: {} for k in nodes}
    for cls in sorted({o.split("|")[0] for o in object_ids}):
        goals = {k for o in object_ids if o.startswith(cls + "|") for k in visible[o]}
        dist = nx.multi_source_dijkstra_path_length(rev, goals)
        for k in nodes:
            if k in goals:
                opt[k][cls] = 5
            elif k in dist:
                x, z, r, h = parse_key(k)
                for t in g.successors(k):
                    if dist.get(t, -9) == dist[k] - 1:
                        tx, tz, tr, th = parse_key(t)
                        a = 0 if (tx, tz) != (x, z) else 3 + (th > h) if th != h else 1 + ((tr - r) % 360 == 45)
                        opt[k][cls] = min(opt[k].get(cls, 9), a)
    (folder / "optimal_action.json").write_text(json.dumps(opt))
    with h5py.File(folder / "resnet18_featuremap.hdf5", "w") as f:
        for k in nodes:
            f.create_dataset(k, data=rng.random((1, 512, 7, 7), dtype=np.float32))
    with h5py.File(folder / "detr_features_22cls.hdf5", "w") as f:
        for k in nodes:
            n = int(rng.integers(0, 5))
            rows = rng.random((n, 264), dtype=np.float32)
            rows[:, 257] = rng.integers(1, 24, n)  # 23 = no object
            f.create_dataset(k, data=rows)
    return nodes, visible


@pytest.fixture(scope="module")
def peer_root(tmp_path_factory, shared_thor):
    root = tmp_path_factory.mktemp("Scene_Data")
    reach = json.loads((shared_thor / "reachable" / "ithor.json").read_text())
    records = load_pickle(shared_thor / "episodes" / "kitchen_val_22.pkl")
    rng = np.random.default_rng(0)
    info = {}
    for n, scene in enumerate(SCENES):
        eps = [r for r in records if r["scene"] == scene]
        x0, z0, _, _ = parse_key(eps[0]["state"])
        cells = sorted(map(tuple, reach[scene]), key=lambda c: (np.hypot(c[0] - x0, c[1] - z0), c))[:N_CELLS]
        ids = sorted({o for r in eps for o in r["task_data"]})
        info[scene] = write_peer_scene(root / scene, cells, ids, rng, use_metadata=(n == 4),
                                       edges_key="edges" if n == 3 else "links") + (cells,)
    (root / "test_val_split").mkdir()
    shutil.copy(shared_thor / "episodes" / "kitchen_val_22.pkl", root / "test_val_split")
    return root, info, records


def test_opens_every_scene_of_a_peer_dataset(peer_root):
    root, info, _ = peer_root
    ds = OfflineDataset(root)
    assert ds.manifest is None and ds.scenes == list(SCENES) and ds.incomplete == {}
    assert ds.room_types() == ["kitchen"]
    for scene in SCENES:
        nodes, visible, cells = info[scene]
        sd = ds.open_scene(scene)
        assert sorted(sd.keys) == sorted(nodes) and sd.room_type == "kitchen"
        ours = build_state_space(np.array(cells))  # the same rule gives the same graph
        for k in ours.keys:
            i, j = ours.index[k], sd.index[k]
            assert [ours.keys[t] if t >= 0 else None for t in ours.succ[i]] == \
                   [sd.keys[t] if t >= 0 else None for t in sd.succ[j]]
        for o, keys in visible.items():
            c = CLASS_INDEX[o.split("|")[0]]
            assert all(sd.class_visible[sd.index[k], c] for k in keys)
        with h5py.File(root / scene / "resnet18_featuremap.hdf5") as f:
            for k in nodes[:20]:
                np.testing.assert_array_equal(sd.resnet(sd.index[k])[0], f[k][0])
        with h5py.File(root / scene / "detr_features_22cls.hdf5") as f:
            for k in nodes[:20]:
                np.testing.assert_array_equal(sd.detr(sd.index[k]), f[k][()])
        assert sd.object_matrix(np.arange(4)).shape == (4, 22, 261)


def test_reads_and_resolves_the_released_val_pickle(peer_root):
    root, info, records = peer_root
    ds = OfflineDataset(root)
    episodes = ds.episodes("val")
    assert len(episodes) == 1000
    assert [(e.scene, e.state, e.goal_object_type, list(e.task_data)) for e in episodes] == \
           [(r["scene"], r["state"], r["goal_object_type"], r["task_data"]) for r in records]
    res = ds.resolve(episodes, warn=False)
    scenes = {name: ds.open_scene(name, with_features=False) for name in SCENES}
    expect, far = 0, set()
    for i, e in enumerate(episodes):
        sd = scenes[e.scene]
        c = CLASS_INDEX[e.goal_object_type]
        s = sd.index.get(e.state)
        if s is None or sd.dist[c, s] < 1:  # snapped, unless the graph's 8 cells are beyond the limit
            x, z, _, _ = parse_key(e.state)
            reach = sd.poses[sd.dist[c] >= 1]
            if np.hypot(reach[:, 0] - x, reach[:, 1] - z).min().round(3) > SNAP_LIMIT_M:
                far.add(i)
            else:
                expect += 1
    assert {i for i, _ in res.skipped} == res.too_far == far and 0 < len(far) < 1000
    assert all("starts are snapped within" in why for _, why in res.skipped)
    assert res.snapped == expect and 0 < expect < 1000 and len(res.episodes) == 1000 - len(far)
    kept = [e for i, e in enumerate(episodes) if i not in far]
    for before, after in zip(kept, res.episodes):
        sd = scenes[after.scene]
        c = CLASS_INDEX[after.goal_object_type]
        assert after.best_length == sd.dist[c, sd.index[after.state]] >= 1
        if before.state in sd.index:
            assert after.state == before.state or sd.dist[c, sd.index[before.state]] < 1


def test_check_finds_no_errors_in_the_scene_files(peer_root):
    root, _, _ = peer_root
    problems = check_dataset(root)
    assert not [p for p in problems if "test_val_split" not in p.file], problems[:5]
    starts = [p for p in problems if "start state not in the graph" in p.message]
    assert starts and all(p.severity == "warning" for p in starts)


def test_optimal_action_file_agrees_with_bfs(peer_root):
    root, _, _ = peer_root
    sd = OfflineDataset(root).open_scene("FloorPlan21")
    opt = json.loads((root / "FloorPlan21" / "optimal_action.json").read_text())
    for k, per_class in opt.items():
        for cls, a in per_class.items():
            assert sd.optimal[TARGET_CLASSES.index(cls), sd.index[k]] == a
