"""Round trip of the format: a hand-made scene through every writer and back through OfflineDataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtnav.constants import CLASS_INDEX, DONE, TARGET_CLASSES
from mtnav.offline.compact import COMPACT_FILE, CompactStore, read_compact, write_compact
from mtnav.offline.episodes import draw_episodes, write_episodes
from mtnav.offline.errors import DatasetError
from mtnav.offline.layout import GRID_FILE, OPTIMAL_ACTION_FILE, VISIBLE_MAP_FILE, read_grid
from mtnav.offline.manifest import Manifest, read_manifest, write_manifest
from mtnav.offline.reader import COMPLETE_MARKER, FEATURE_TABLES_FILE, OfflineDataset
from mtnav.offline.writer import dense_from_store, write_scene
from mtnav.perception.features import scene_salt
from mtnav.world.scene import Scene, SceneObject
from offline_support import CELLS_3X3, compact_for, small_scene, tables


def _scene_json(name: str) -> Scene:
    return Scene(name=name, room_type="kitchen", floor=(0, 0, 2, 2),
                 objects=[SceneObject("Fridge|+00.90|+00.00|+00.25", "Fridge", (0.9, 0.9, 0.25), (0.5, 1.8, 0.5))],
                 reachable=CELLS_3X3, source="thor")


@pytest.fixture()
def built(tmp_path):
    """A compact dataset of one scene and a dense one of the same scene, both with manifests and episodes."""
    t = tables()
    (tmp_path / "c").mkdir()
    t.save(tmp_path / "c" / FEATURE_TABLES_FILE)
    scene = small_scene("FloorPlan1")
    cf = compact_for(scene)
    write_scene(tmp_path / "c" / "FloorPlan1", scene, compact=cf, scene=_scene_json("FloorPlan1"))
    dense = dense_from_store(CompactStore(cf, t, scene_salt("FloorPlan1")))
    write_scene(tmp_path / "d" / "FloorPlan1", scene, dense=dense)
    for kind in ("c", "d"):
        write_manifest(tmp_path / kind, Manifest(source="thor", seed=3, scenes={"FloorPlan1": "kitchen"},
                                                 features="compact" if kind == "c" else "dense",
                                                 noise=t.noise.to_dict(), build={"by": "test"}))  # the tables' own
    episodes = draw_episodes(scene, 20, np.random.default_rng(0))
    write_episodes(tmp_path / "c", "kitchen", "val", episodes)
    return tmp_path, scene, cf, episodes


def test_arrays_survive_the_round_trip(built):
    root, scene, cf, _ = built
    for kind in ("c", "d"):
        ds = OfflineDataset(root / kind)
        assert ds.scenes == ["FloorPlan1"] and ds.incomplete == {}
        back = ds.open_scene("FloorPlan1")
        assert back.keys == scene.keys and back.room_type == "kitchen"
        for name in ("poses", "succ", "object_class", "class_visible", "dist", "optimal", "object_visible"):
            np.testing.assert_array_equal(getattr(back, name), getattr(scene, name), err_msg=name)
        assert back.object_ids == scene.object_ids
        assert ds.features_kind == ("compact" if kind == "c" else "dense")
        assert ds.open_scene("FloorPlan1") is back  # cached


def test_compact_and_dense_stores_give_the_same_features(built):
    root, scene, cf, _ = built
    c = OfflineDataset(root / "c").open_scene("FloorPlan1")
    d = OfflineDataset(root / "d").open_scene("FloorPlan1")
    states = np.arange(scene.num_states)
    np.testing.assert_array_equal(c.resnet(states), d.resnet(states))
    np.testing.assert_array_equal(c.object_matrix(states), d.object_matrix(states))
    for s in range(scene.num_states):
        np.testing.assert_array_equal(c.detr(s), d.detr(s))
    assert c.resnet(3).shape == (1, 512, 7, 7) and c.object_matrix([1, 2]).shape == (2, 22, 261)


def test_object_matrix_is_the_best_detection_of_each_label(built):
    root, scene, cf, _ = built
    d = OfflineDataset(root / "d").open_scene("FloorPlan1")
    for s in range(scene.num_states):
        rows = d.detr(s)
        om = d.object_matrix(s)[0]
        for c in range(22):
            mine = rows[rows[:, 257] == c + 1]
            if len(mine) == 0:
                assert not om[c].any()
                continue
            best = mine[np.argmax(mine[:, 256])]
            np.testing.assert_array_equal(om[c, :256], best[:256])
            np.testing.assert_allclose(om[c, 256:260], best[260:264] / 300, rtol=1e-6)
            assert om[c, 260] == best[256]


def test_field_files_hold_what_the_peers_expect(built):
    root, scene, _, _ = built
    folder = root / "c" / "FloorPlan1"
    vis = json.loads((folder / VISIBLE_MAP_FILE).read_text())
    fridge = "Fridge|+00.90|+00.00|+00.25"
    assert sorted(vis[fridge]) == sorted(k for k, v in zip(scene.keys, scene.object_visible[:, 0]) if v)
    opt = json.loads((folder / OPTIMAL_ACTION_FILE).read_text())
    present = {TARGET_CLASSES[c] for c in scene.present_classes()}
    assert present == {"Fridge", "Pot"}
    assert set(opt) == set(scene.keys) and all(set(v) <= present for v in opt.values())
    k = next(k for k, v in zip(scene.keys, scene.object_visible[:, 0]) if v)
    assert opt[k]["Fridge"] == DONE
    cells, y = read_grid(folder / GRID_FILE)
    assert sorted(map(tuple, cells.tolist())) == sorted(map(tuple, CELLS_3X3.tolist()))
    assert y == pytest.approx(0.9009995)
    assert json.loads((folder / COMPLETE_MARKER).read_text())["files"]
    desc = OfflineDataset(root / "c").open_scene("FloorPlan1").scene_description()
    assert desc.name == "FloorPlan1" and desc.objects[0].object_type == "Fridge"


def test_manifest_and_episodes_round_trip(built):
    root, scene, _, episodes = built
    m = read_manifest(root / "c")
    assert m.seed == 3 and m.scenes == {"FloorPlan1": "kitchen"} and m.noise == tables().noise.to_dict()
    ds = OfflineDataset(root / "c")
    assert ds.episodes("val") == episodes
    assert ds.episodes("val", ["kitchen"]) == episodes
    with pytest.raises(DatasetError, match="no test episodes for kitchen"):
        ds.episodes("test", ["kitchen"])


def test_compact_store_is_reordered_to_the_graph(tmp_path):
    scene = small_scene()
    cf = compact_for(scene)
    path = tmp_path / COMPACT_FILE
    perm = np.random.default_rng(1).permutation(scene.num_states)
    write_compact(path, [scene.keys[i] for i in perm], cf.take(perm))
    back = read_compact(path, scene.keys)
    for name in ("view_codes", "det_offsets", "det_label", "det_score", "det_box", "det_instance"):
        np.testing.assert_array_equal(getattr(back, name), getattr(cf, name), err_msg=name)
    with pytest.raises(DatasetError) as e:
        read_compact(path, scene.keys + ["9.00|9.00|0|0"])
    assert e.value.key == "9.00|9.00|0|0"


def test_an_incomplete_scene_is_refused(built):
    root, _, _, _ = built
    (root / "c" / "FloorPlan1" / COMPLETE_MARKER).unlink()
    ds = OfflineDataset(root / "c")
    assert ds.scenes == [] and "FloorPlan1" in ds.incomplete
    with pytest.raises(DatasetError, match="incomplete"):
        ds.open_scene("FloorPlan1")
    with pytest.raises(DatasetError, match="no such scene"):
        ds.open_scene("FloorPlan2")


def test_a_failed_write_leaves_the_scene_incomplete(built):
    root, scene, cf, _ = built
    bad = compact_for(scene)
    bad.det_label[0] = 99  # refused by the compact writer, after the JSON files were rewritten
    with pytest.raises(ValueError):
        write_scene(root / "c" / "FloorPlan1", scene, compact=bad)
    ds = OfflineDataset(root / "c")
    assert "FloorPlan1" in ds.incomplete
    assert not list((root / "c" / "FloorPlan1").glob(".*.tmp"))  # no temporary files left behind


def test_scene_data_derives_what_is_not_given():
    scene = small_scene()
    c = CLASS_INDEX["Pot"]
    assert scene.class_visible[:, c].sum() == scene.object_visible[:, [2, 3]].any(axis=1).sum()
    assert scene.object_class.tolist() == [CLASS_INDEX["Fridge"], -1, c, c]
    with pytest.raises(DatasetError, match="not in the graph"):
        scene.state("7.00|7.00|0|0")
    with pytest.raises(DatasetError, match="without features"):
        scene.resnet(0)


class _ExpandOnly:
    """Tables offering only the two expansions (no batched object_matrix), as a minimal expander would."""

    def __init__(self, tables):
        self.expand_resnet = tables.expand_resnet
        self.expand_detr = tables.expand_detr


def test_an_expander_without_object_matrix_gives_the_same_matrices():
    scene = small_scene()
    cf = compact_for(scene)
    t = tables()
    full = CompactStore(cf, t, salt=11)
    minimal = CompactStore(cf, _ExpandOnly(t), salt=11, keep_resnet=False)
    states = np.arange(scene.num_states)
    np.testing.assert_array_equal(minimal.object_matrix(states), full.object_matrix(states))
    np.testing.assert_array_equal(minimal.resnet(states[:5]), full.resnet(states[:5]))
    np.testing.assert_array_equal(full.resnet([4, 4, 2]), t.expand_resnet(cf.view_codes[[4, 4, 2]], [4, 4, 2], salt=11))
    assert not np.array_equal(CompactStore(cf, t, salt=12).resnet(0), full.resnet(0))  # the salt matters
