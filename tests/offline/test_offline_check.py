"""``check_dataset`` reports every problem of a deliberately broken dataset at once, naming file and key."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from mtnav.offline.check import check_dataset
from mtnav.offline.compact import CompactStore
from mtnav.offline.episodes import Episode, draw_episodes, write_episodes
from mtnav.offline.manifest import Manifest, write_manifest
from mtnav.offline.reader import FEATURE_TABLES_FILE
from mtnav.offline.writer import dense_from_store, write_scene
from mtnav.perception.features import scene_salt
from offline_support import compact_for, small_scene, tables


def _build(root):
    t = tables()
    root.mkdir()
    t.save(root / FEATURE_TABLES_FILE)
    scenes = {}
    for name in ("FloorPlan1", "FloorPlan2", "FloorPlan3"):
        sd = small_scene(name)
        cf = compact_for(sd)
        dense = dense_from_store(CompactStore(cf, t, scene_salt(name))) if name == "FloorPlan2" else None
        write_scene(root / name, sd, compact=None if dense else cf, dense=dense)
        scenes[name] = sd
    write_manifest(root, Manifest(source="thor", seed=3, features="compact",
                                  scenes={"FloorPlan1": "kitchen", "FloorPlan2": "kitchen", "FloorPlan3": "kitchen",
                                          "FloorPlan4": "kitchen"}))
    write_episodes(root, "kitchen", "val", draw_episodes(scenes["FloorPlan1"], 5, np.random.default_rng(0)))
    return scenes


def test_a_sound_dataset_has_no_errors(tmp_path):
    _build(tmp_path / "ds")
    problems = check_dataset(tmp_path / "ds")
    assert [str(p) for p in problems if p.severity == "error"] == ["error: " + str(tmp_path / "ds" / "FloorPlan4")
                                                                   + ": scene listed in the manifest has no folder"]


def test_reports_every_problem_with_file_and_key(tmp_path):
    root = tmp_path / "ds"
    scenes = _build(root)
    sd = scenes["FloorPlan1"]
    f1 = root / "FloorPlan1"
    # 1. an edge no action explains
    g = json.loads((f1 / "graph.json").read_text())
    g["links"].append({"source": "0.00|0.00|0|0", "target": "0.50|0.50|0|0"})
    (f1 / "graph.json").write_text(json.dumps(g))
    # 2. a visibility key outside the graph
    vis = json.loads((f1 / "visible_object_map_1.5.json").read_text())
    vis["Fridge|+00.90|+00.00|+00.25"].append("5.00|5.00|0|0")
    (f1 / "visible_object_map_1.5.json").write_text(json.dumps(vis))
    # 3. a wrong optimal action and an unknown class
    opt = json.loads((f1 / "optimal_action.json").read_text())
    far = next(k for k in sd.keys if sd.dist[8, sd.index[k]] > 2)  # Fridge is class 8
    opt[far]["Fridge"] = 5
    opt[sd.keys[0]]["Unicorn"] = 0
    (f1 / "optimal_action.json").write_text(json.dumps(opt))
    # 4. a missing dense dataset and a wrongly shaped one in FloorPlan2
    with h5py.File(root / "FloorPlan2" / "resnet18_featuremap.hdf5", "a") as f:
        del f[sd.keys[3]]
        del f[sd.keys[4]]
        f.create_dataset(sd.keys[4], data=np.zeros((1, 256, 7, 7), np.float32))
    # 5. an incomplete scene, whose compact store has a view code outside the vocabulary
    (root / "FloorPlan3" / ".complete").unlink()
    with h5py.File(root / "FloorPlan3" / "features.h5", "a") as f:
        f["view_codes"][7, 3] = 60000
    # 6. episodes: an unknown scene, a goal never visible, a start outside the graph
    eps = [Episode("FloorPlan9", "0.00|0.00|0|0", "Fridge", ()), Episode("FloorPlan1", "0.00|0.00|0|0", "Toaster", ()),
           Episode("FloorPlan1", "0.10|0.00|0|0", "Fridge", ("Fridge|+00.90|+00.00|+00.25",))]
    write_episodes(root, "kitchen", "test", eps)

    problems = check_dataset(root)
    found = {(p.file.replace(str(root), "<root>"), p.key, p.severity) for p in problems}
    expected = {
        ("<root>/FloorPlan1/graph.json", "0.00|0.00|0|0 -> 0.50|0.50|0|0", "error"),
        ("<root>/FloorPlan1/visible_object_map_1.5.json", "Fridge|+00.90|+00.00|+00.25 / 5.00|5.00|0|0", "error"),
        ("<root>/FloorPlan1/optimal_action.json", f"{far} / Fridge", "error"),
        ("<root>/FloorPlan1/optimal_action.json", f"{sd.keys[0]} / Unicorn", "error"),
        ("<root>/FloorPlan2/resnet18_featuremap.hdf5", sd.keys[3], "error"),
        ("<root>/FloorPlan2/resnet18_featuremap.hdf5", sd.keys[4], "error"),
        ("<root>/FloorPlan3/.complete", "", "error"),
        ("<root>/FloorPlan3/features.h5", sd.keys[7], "error"),
        ("<root>/FloorPlan4", "", "error"),
        ("<root>/test_val_split/kitchen_test_22.pkl", "[0] FloorPlan9 0.00|0.00|0|0 Fridge", "error"),
        ("<root>/test_val_split/kitchen_test_22.pkl", "[1] FloorPlan1 0.00|0.00|0|0 Toaster", "error"),
        ("<root>/test_val_split/kitchen_test_22.pkl", "[2] FloorPlan1 0.10|0.00|0|0 Fridge", "warning"),
    }
    assert expected <= found, expected - found
    # the JSON twin of the test list is checked too
    assert ("<root>/test_val_split/kitchen_test_22.json", "[1] FloorPlan1 0.00|0.00|0|0 Toaster", "error") in found
    assert all(str(p).startswith(("error: ", "warning: ")) for p in problems)


def test_broken_files_are_one_problem_each_and_checking_goes_on(tmp_path):
    root = tmp_path / "ds"
    _build(root)
    (root / "FloorPlan1" / "graph.json").write_text("{broken")
    (root / "FloorPlan2" / "detr_features_22cls.hdf5").write_bytes(b"not hdf5")
    (root / "test_val_split" / "kitchen_val_22.pkl").write_bytes(b"\x80\x03cposix\nsystem\n.")
    problems = check_dataset(root)
    msgs = {(p.file.replace(str(root), "<root>"), p.message.split(" (")[0]) for p in problems}
    assert ("<root>/FloorPlan1/graph.json", "not valid JSON") in msgs
    assert ("<root>/FloorPlan2/detr_features_22cls.hdf5", "not a readable HDF5 file") in msgs
    refused = [p for p in problems if p.key == "posix.system"]
    assert refused and refused[0].file.endswith("kitchen_val_22.pkl")


def test_a_missing_root_is_one_problem(tmp_path):
    problems = check_dataset(tmp_path / "nowhere")
    assert len(problems) == 1 and problems[0].message == "no such dataset folder"


def _by_file(problems, path):
    return [p for p in problems if p.file == str(path)]


def test_damaged_feature_tables_are_errors(tmp_path):
    """NaN or replaced values in feature_tables.h5 read without complaint but zero the agent's SR: the check
    refuses non-finite values and compares the tables with those rebuilt from their seed."""
    root = tmp_path / "ds"
    _build(root)
    path = root / FEATURE_TABLES_FILE
    assert _by_file(check_dataset(root), path) == []
    with h5py.File(path, "r+") as f:
        f["image_bank"][0, :3] = np.nan
    nan = _by_file(check_dataset(root), path)
    assert len(nan) == 1 and "non-finite" in nan[0].message and nan[0].severity == "error"
    tables().save(path)
    with h5py.File(path, "r+") as f:
        shape = f["class_table"].shape
        f["class_table"][...] = np.random.default_rng(0).random(shape, dtype=np.float32)
        f["variant_rows"][0, 0] += 1
    replaced = _by_file(check_dataset(root), path)
    assert {p.key for p in replaced} == {"class_table", "variant_rows"}
    assert all("rebuilt from seed 3" in p.message for p in replaced)
    tables(seed=4).save(path)  # sound tables, but not this dataset's
    assert [p.key for p in _by_file(check_dataset(root), path)] == ["seed"]


def test_non_finite_dense_feature_maps_are_errors(tmp_path):
    root = tmp_path / "ds"
    scenes = _build(root)
    keys = scenes["FloorPlan2"].keys
    path = root / "FloorPlan2" / "resnet18_featuremap.hdf5"
    with h5py.File(path, "r+") as f:
        f[keys[5]][0, 7, 3, 3] = np.nan
        f[keys[6]][0, 0, 0, 0] = np.inf
    bad = _by_file(check_dataset(root), path)
    assert {(p.key, p.severity) for p in bad} == {(keys[5], "error"), (keys[6], "error")}
    assert all("non-finite" in p.message for p in bad)


def test_a_complete_scene_the_manifest_does_not_list_is_an_error(tmp_path):
    root = tmp_path / "ds"
    _build(root)
    write_scene(root / "FloorPlan5", small_scene("FloorPlan5"), compact=compact_for(small_scene("FloorPlan5")))
    lost = [p for p in check_dataset(root) if p.key == "FloorPlan5"]
    assert len(lost) == 1 and lost[0].file == str(root / "manifest.json") and lost[0].severity == "error"


def test_empty_or_disagreeing_episode_lists_and_far_starts_are_errors(tmp_path):
    root = tmp_path / "ds"
    _build(root)
    write_episodes(root, "kitchen", "test", [])
    js = root / "test_val_split" / "kitchen_val_22.json"
    records = json.loads(js.read_text())
    records[1]["goal_object_type"] = "Toaster" if records[1]["goal_object_type"] != "Toaster" else "Fridge"
    records[3]["state"] = "9.00|9.00|0|0"  # a start 12 m from any state: no longer this episode
    js.write_text(json.dumps(records))
    found = {(p.file.replace(str(root), "<root>"), p.key.split(" ")[0], p.severity): p.message
             for p in check_dataset(root)}
    assert found[("<root>/test_val_split/kitchen_test_22.pkl", "", "error")] == "holds no episodes"
    assert found[("<root>/test_val_split/kitchen_test_22.json", "", "error")] == "holds no episodes"
    assert "in 2 of 5 episodes (first: [1])" in found[("<root>/test_val_split/kitchen_val_22.json", "", "error")]
    assert "starts are snapped within 1 m" in found[("<root>/test_val_split/kitchen_val_22.json", "[3]", "error")]


def test_a_scene_file_that_is_not_an_object_and_leftover_temporary_files(tmp_path):
    root = tmp_path / "ds"
    _build(root)
    (root / "FloorPlan1" / "scene.json").write_text("[1, 2]")
    (root / "FloorPlan1" / ".graph.json.k2j4h1x9.tmp").write_text("{")
    found = {(p.file.replace(str(root), "<root>"), p.severity): p.message for p in check_dataset(root)}
    assert "JSON object, got a list" in found[("<root>/FloorPlan1/scene.json", "error")]
    assert "interrupted write" in found[("<root>/FloorPlan1/.graph.json.k2j4h1x9.tmp", "warning")]


def test_cli_max_problems_must_not_be_negative(tmp_path, capsys):
    from mtnav.cli.main import main

    root = tmp_path / "ds"
    _build(root)
    assert main(["data", "check", str(root), "--max-problems", "-1"]) == 2
    assert "--max-problems must be >= 0, got -1" in capsys.readouterr().err
    assert main(["data", "check", str(root), "--max-problems", "0"]) == 1  # FloorPlan4 has no folder
    out = capsys.readouterr()
    assert out.out.splitlines()[0] == "... and 1 more" and "1 error(s)" in out.err  # then the grid sources


def _refusal(root, scene):
    from mtnav.offline.errors import DatasetError
    from mtnav.offline.reader import OfflineDataset

    with pytest.raises(DatasetError) as e:
        OfflineDataset(root).open_scene(scene)
    return str(e.value)


def test_the_reader_refuses_what_check_reports_as_an_error(tmp_path):
    """Eval and train open scenes through OfflineDataset: a NaN map or a DETR row labelled 0 in a dense store, and
    a complete scene the manifest does not list, are refused there with check's own message."""
    from mtnav.contracts import DETR_LABEL_COL

    root = tmp_path / "ds"
    scenes = _build(root)
    keys = scenes["FloorPlan2"].keys
    resnet, detr = root / "FloorPlan2" / "resnet18_featuremap.hdf5", root / "FloorPlan2" / "detr_features_22cls.hdf5"
    with h5py.File(resnet, "r+") as f:
        f[keys[5]][0, 7, 3, 3] = np.nan
    with h5py.File(detr, "r+") as f:
        row = next(k for k in keys if f[k].shape[0])
        f[row][0, DETR_LABEL_COL] = 0
    errors = [str(p).removeprefix("error: ") for p in check_dataset(root)
              if p.severity == "error" and p.file in (str(resnet), str(detr))]
    assert errors[0] == f"{resnet} [{keys[5]}]: non-finite values (NaN or inf) in the feature map"
    assert errors[1] == f"{detr} [{row}]: rows with a label outside 1..23 or non-finite values"
    assert _refusal(root, "FloorPlan2") == errors[0]
    with h5py.File(resnet, "r+") as f:
        f[keys[5]][0, 7, 3, 3] = 0.0
    assert _refusal(root, "FloorPlan2") == errors[1]
    write_scene(root / "FloorPlan5", small_scene("FloorPlan5"), compact=compact_for(small_scene("FloorPlan5")))
    unlisted = [str(p).removeprefix("error: ") for p in check_dataset(root) if p.key == "FloorPlan5"]
    assert _refusal(root, "FloorPlan5") == unlisted[0]
