"""The build pipeline: world → perception → the field's files, resumable, refusing to mix datasets."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mtnav.offline.build import BuildOptions, build_dataset, resolve_scenes
from mtnav.testing.datasets import TEST_SCENES
from mtnav.offline.check import check_dataset
from mtnav.offline.reader import COMPLETE_MARKER, OfflineDataset

pytestmark = pytest.mark.data


def test_test_dataset_is_complete_and_valid(test_dataset):
    ds = OfflineDataset(test_dataset)
    assert ds.scenes == sorted(TEST_SCENES, key=lambda s: ds.scenes.index(s))  # all four, none incomplete
    assert set(ds.scenes) == set(TEST_SCENES) and not ds.incomplete
    errors = [p for p in check_dataset(test_dataset) if p.severity == "error"]
    assert errors == []
    assert ds.split_scenes("train") == ["FloorPlan1", "FloorPlan402"]
    assert ds.split_scenes("val") == ["FloorPlan21"] and ds.split_scenes("test") == ["FloorPlan424"]
    manifest = json.loads((test_dataset / "manifest.json").read_text())
    assert manifest["source"] == "thor" and manifest["build"]["reachable"] == "reconstructed"


def test_episodes_are_drawn_on_val_and_test_scenes_only(test_dataset):
    ds = OfflineDataset(test_dataset)
    val, test = ds.episodes("val"), ds.episodes("test")
    assert {e.scene for e in val} == {"FloorPlan21"} and {e.scene for e in test} == {"FloorPlan424"}
    assert len(val) == len(test) == 20
    for e in val + test:
        data = ds.open_scene(e.scene, with_features=False)
        s = data.state(e.state)
        c = data.object_class[[data.object_ids.index(t) for t in e.task_data]]
        assert (c == c[0]).all()
        assert data.poses[s, 3] == 0  # starts look straight ahead, as the peers' do
        assert data.dist[c[0], s] == e.best_length >= 1


def test_every_target_class_seen_somewhere_is_reachable_in_kitchen(test_dataset):
    data = OfflineDataset(test_dataset).open_scene("FloorPlan1", with_features=False)
    present = data.present_classes()
    assert len(present) >= 8  # a real kitchen shows many of the 22 classes
    # The shortest distance is 1 exactly where the class is visible, and larger elsewhere.
    for c in present:
        assert ((data.dist[c] == 1) == data.class_visible[:, c]).all()


def test_resume_skips_complete_scenes_and_rebuilds_an_interrupted_one(tmp_path):
    root = tmp_path / "d"
    opts = BuildOptions(scenes=["FloorPlan402"], episodes_per_scene=0, workers=1, grids="reconstructed")
    first = build_dataset(root, opts)
    assert first.built == ["FloorPlan402"]
    before = (root / "FloorPlan402" / "features.h5").read_bytes()
    again = build_dataset(root, opts)
    assert again.built == [] and again.skipped == ["FloorPlan402"]
    # A scene whose marker is missing (as after a kill mid-write) is not read as complete, and is rebuilt.
    (root / "FloorPlan402" / COMPLETE_MARKER).unlink()
    assert "FloorPlan402" in OfflineDataset(root).incomplete
    third = build_dataset(root, opts)
    assert third.built == ["FloorPlan402"]
    assert (root / "FloorPlan402" / "features.h5").read_bytes() == before  # deterministic


def test_a_dataset_refuses_another_seed(tmp_path):
    root = tmp_path / "d"
    build_dataset(root, BuildOptions(scenes=["FloorPlan402"], episodes_per_scene=0, workers=1, grids="reconstructed"))
    with pytest.raises(ValueError, match="seed"):
        build_dataset(root, BuildOptions(scenes=["FloorPlan402"], seed=1, episodes_per_scene=0, workers=1,
                                                grids="reconstructed"))


def test_dense_build_equals_compact_expansion(tmp_path):
    root = tmp_path / "dense"
    build_dataset(root, BuildOptions(scenes=["FloorPlan402"], dense=True, episodes_per_scene=0, workers=1,
                                     grids="reconstructed"))
    assert (root / "FloorPlan402" / "resnet18_featuremap.hdf5").is_file()
    compact = OfflineDataset(root).open_scene("FloorPlan402")
    # Hide the compact store: the reader must then serve the dense files, with identical features.
    only_dense = tmp_path / "only_dense"
    shutil.copytree(root, only_dense)
    (only_dense / "FloorPlan402" / "features.h5").unlink()
    dense = OfflineDataset(only_dense).open_scene("FloorPlan402")
    states = np.arange(0, compact.num_states, 37)
    np.testing.assert_array_equal(dense.resnet(states), compact.resnet(states))
    np.testing.assert_array_equal(dense.object_matrix(states), compact.object_matrix(states))
    for s in states[:10]:
        np.testing.assert_array_equal(dense.detr(int(s)), compact.detr(int(s)))


def test_scene_groups_and_unknown_names():
    assert len(resolve_scenes(BuildOptions())) == 120
    assert resolve_scenes(BuildOptions(scenes=["val"]))[:2] == ["FloorPlan21", "FloorPlan23"]
    assert len(resolve_scenes(BuildOptions(scenes=["robothor"]))) == 75
    with pytest.raises(ValueError, match="FloorPlan999"):
        resolve_scenes(BuildOptions(scenes=["FloorPlan999"]))
    assert len(resolve_scenes(BuildOptions(source="procedural", count=2))) == 10


def test_procedural_build_with_splits(tmp_path):
    root = tmp_path / "proc"
    build_dataset(root, BuildOptions(source="procedural", count=5, room_types=("bathroom",), episodes_per_scene=5,
                                     workers=1))
    ds = OfflineDataset(root)
    assert len(ds.scenes) == 5
    assert len(ds.split_scenes("train")) == 3 and len(ds.split_scenes("val")) == 1
    assert len(ds.episodes("val")) == 5 and len(ds.episodes("test")) == 5
    assert [p for p in check_dataset(root) if p.severity == "error"] == []


def test_cli_build_check_show(tmp_path):
    root = tmp_path / "cli"
    run = lambda *a: subprocess.run([sys.executable, "-m", "mtnav.cli.main", *a], capture_output=True, text=True)
    r = run("data", "build", "--out", str(root), "--scenes", "FloorPlan402", "--episodes-per-scene", "0",
            "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "built 1 scene" in r.stdout
    r = run("data", "check", str(root))
    assert r.returncode == 0 and "OK" in r.stdout
    png = tmp_path / "map.png"
    key = OfflineDataset(root).open_scene("FloorPlan402", with_features=False).keys[10]
    r = run("data", "show", str(root), "FloorPlan402", f"--state={key}", "--out", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Bad input: a state key not in the graph, and a broken file, each named in one line with exit status 2/1.
    r = run("data", "show", str(root), "FloorPlan402", "--state=9.00|9.00|0|0")
    assert r.returncode == 2 and "9.00|9.00|0|0" in r.stderr and "Traceback" not in r.stderr
    (root / "FloorPlan402" / "grid.json").write_text("{not json")
    r = run("data", "check", str(root))
    assert r.returncode == 1 and "grid.json" in r.stdout


def test_cli_grids_measures_reconstruction_against_real_grids(shared_thor, tmp_path):
    grids = json.loads((shared_thor / "reachable" / "ithor.json").read_text())
    small = tmp_path / "two.json"
    small.write_text(json.dumps({k: grids[k] for k in ("FloorPlan1", "FloorPlan402")}))
    r = subprocess.run([sys.executable, "-m", "mtnav.cli.main", "data", "grids", str(small)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(report) == {"reconstructed"}  # no wheel in the tests' cache and no downloads: the rebuild only
    assert "no real grids" in r.stderr
    rows = report["reconstructed"]
    assert set(rows) == {"kitchen", "bathroom"}
    assert rows["kitchen"]["n_truth"] == len(grids["FloorPlan1"])
    assert rows["kitchen"]["recall"] > 0.85 and rows["bathroom"]["recall"] > 0.8


def test_a_build_holds_an_exclusive_lock_on_its_folder(tmp_path, monkeypatch):
    """Two builds into one folder each rewrote manifest.json from what they had read: scenes were lost. A build
    now holds an exclusive lock on the folder, so a second one waits (and says so)."""
    import fcntl
    import os
    import threading

    import mtnav.offline.build as build
    from mtnav.fileio import exclusive_lock

    root = tmp_path / "d"
    held = []
    real = build.prepare_root

    def probe(r, *args):
        fd = os.open(r, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(False)
        except BlockingIOError:
            held.append(True)
        finally:
            os.close(fd)
        return real(r, *args)

    monkeypatch.setattr(build, "prepare_root", probe)
    build_dataset(root, BuildOptions(scenes=["FloorPlan402"], episodes_per_scene=0, workers=1))
    assert held == [True]
    order = []
    with exclusive_lock(root):
        t = threading.Thread(target=lambda: (build_dataset(root, BuildOptions(scenes=["FloorPlan401"],
                                                           episodes_per_scene=0, workers=1)), order.append("b")))
        t.start()
        t.join(1.0)
        order.append("a")
    t.join(120)
    assert order == ["a", "b"]
    assert set(json.loads((root / "manifest.json").read_text())["scenes"][i]["name"] for i in range(2)) == \
        {"FloorPlan401", "FloorPlan402"}


def test_a_rerun_removes_the_temporary_files_of_a_killed_build(tmp_path):
    root = tmp_path / "d"
    opts = BuildOptions(scenes=["FloorPlan402"], episodes_per_scene=0, workers=1)
    build_dataset(root, opts)
    stale = [root / ".feature_tables.h5.a1b2c3d4.tmp", root / "FloorPlan402" / ".features.h5.zz99yy88.tmp",
             root / "test_val_split" / ".bathroom_test_22.json.q1w2e3r4.tmp"]
    for p in stale:
        p.parent.mkdir(exist_ok=True)
        p.write_bytes(b"half")
    keep = root / "FloorPlan402" / "notes.tmp"  # not a name our writers make
    keep.write_text("mine")
    assert {p.file for p in check_dataset(root) if "interrupted write" in p.message} == {str(p) for p in stale}
    build_dataset(root, opts)
    assert not any(p.exists() for p in stale) and keep.exists()


def test_bad_build_options_are_one_line_errors(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(ValueError, match="--out .*afile: is a file"):
        build_dataset(afile, BuildOptions(scenes=["FloorPlan402"], workers=1))
    with pytest.raises(ValueError, match="--seed must be >= 0, got -1"):
        BuildOptions(seed=-1)
    with pytest.raises(ValueError, match="--workers must be >= 1, got 0"):
        BuildOptions(workers=0)
    r = subprocess.run([sys.executable, "-m", "mtnav.cli.main", "data", "build", "--out", str(afile), "--scenes",
                        "FloorPlan402"], capture_output=True, text=True)
    assert r.returncode == 2 and "is a file" in r.stderr and "Traceback" not in r.stderr


def test_episode_lists_are_shuffled_so_any_prefix_spans_the_scenes():
    """The field's lists mix their scenes (the first 250 of kitchen_val_22 hold all five); evaluation and validation
    read prefixes, so ours must too: 5 scenes x 200 episodes, the first 25 and the first 250 cover every scene."""
    from mtnav.offline.build_folder import shuffled_episodes

    eps = [(f"FloorPlan{21 + 2 * k}", i) for k in range(5) for i in range(200)]
    out = shuffled_episodes(eps, 0, "val", "kitchen")
    assert sorted(out) == sorted(eps)  # the same episodes, each once
    assert {s for s, _ in out[:25]} == {s for s, _ in eps} == {s for s, _ in out[:250]}
    assert out == shuffled_episodes(eps, 0, "val", "kitchen") != shuffled_episodes(eps, 1, "val", "kitchen")


def _listed(root) -> list[str]:
    return [s["name"] for s in json.loads((root / "manifest.json").read_text())["scenes"]]


def test_a_killed_build_leaves_a_manifest_of_built_scenes_only(tmp_path, monkeypatch):
    """A build killed after its first scene left a manifest naming every scene it was to build, and a later build
    of another subset then reported success over a dataset that `data check` found broken. The manifest now
    lists a scene once it is complete, never before; a later build merges and names what was left unfinished."""
    import mtnav.offline.build as build

    root = tmp_path / "d"
    real = build.build_one

    def killed_in(name, *args):
        if name == "FloorPlan424":  # the process dies while writing this scene's files
            (root / name).mkdir(exist_ok=True)
            (root / name / "graph.json").write_text("{")
            raise RuntimeError("killed")
        return real(name, *args)

    opts = dict(episodes_per_scene=0, workers=1, grids="reconstructed")
    monkeypatch.setattr(build, "build_one", killed_in)
    with pytest.raises(RuntimeError, match="killed"):
        build_dataset(root, BuildOptions(scenes=["FloorPlan402", "FloorPlan424"], **opts))
    assert _listed(root) == ["FloorPlan402"]
    monkeypatch.setattr(build, "build_one", real)
    with pytest.warns(UserWarning, match="1 scene folder.*left unfinished.*FloorPlan424"):
        build_dataset(root, BuildOptions(scenes=["FloorPlan401"], **opts))
    assert _listed(root) == ["FloorPlan402", "FloorPlan401"]
    errors = [p for p in check_dataset(root) if p.severity == "error"]
    assert errors and all(p.file.startswith(str(root / "FloorPlan424")) for p in errors)  # the unfinished one only
    build_dataset(root, BuildOptions(scenes=["FloorPlan424"], **opts))
    assert _listed(root) == ["FloorPlan402", "FloorPlan401", "FloorPlan424"]
    assert [p for p in check_dataset(root) if p.severity == "error"] == []


def test_scenes_an_older_build_listed_but_never_built_are_dropped(tmp_path):
    """Manifests written by a killed build of an older mtnav name scenes that are not there: the next build lists
    only what is complete, in the order the manifest had."""
    root = tmp_path / "d"
    opts = dict(episodes_per_scene=0, workers=1, grids="reconstructed")
    build_dataset(root, BuildOptions(scenes=["FloorPlan402"], **opts))
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["scenes"].insert(0, {"name": "FloorPlan403", "room_type": "bathroom"})
    manifest["build"]["splits"]["train"].insert(0, "FloorPlan403")
    (root / "manifest.json").write_text(json.dumps(manifest))
    build_dataset(root, BuildOptions(scenes=["FloorPlan401"], **opts))
    assert _listed(root) == ["FloorPlan402", "FloorPlan401"]
    splits = json.loads((root / "manifest.json").read_text())["build"]["splits"]
    assert splits["train"] == ["FloorPlan402", "FloorPlan401"]


def test_complete_scenes_a_killed_build_left_unlisted_are_adopted(tmp_path, notices):
    """kill -9 of a multi-worker build after a worker finished a scene but before the parent listed it left a
    complete scene folder that the manifest does not name; the next build of another subset exited 0 and `data
    check` then rejected the folder. The next build now lists such scenes (the folder's own manifest was written
    before any of them was built, so they were built under its options)."""
    root = tmp_path / "d"
    opts = dict(episodes_per_scene=0, workers=1, grids="reconstructed")
    build_dataset(root, BuildOptions(scenes=["FloorPlan402", "FloorPlan401"], **opts))
    manifest = json.loads((root / "manifest.json").read_text())  # as the killed build left it: 401 unlisted
    manifest["scenes"] = [s for s in manifest["scenes"] if s["name"] != "FloorPlan401"]
    manifest["build"]["splits"] = {k: [n for n in v if n != "FloorPlan401"]
                                   for k, v in manifest["build"]["splits"].items()}
    manifest["grids"] = {k: v for k, v in manifest.get("grids", {}).items() if k != "FloorPlan401"}
    (root / "manifest.json").write_text(json.dumps(manifest))
    assert any(p.key == "FloorPlan401" and "does not list this complete scene" in p.message for p in check_dataset(root)
               if p.severity == "error")
    build_dataset(root, BuildOptions(scenes=["FloorPlan403"], **opts))
    assert set(_listed(root)) == {"FloorPlan401", "FloorPlan402", "FloorPlan403"}
    assert [p for p in check_dataset(root) if p.severity == "error"] == []
    assert "1 complete scene(s) that an interrupted build left unlisted are listed now: FloorPlan401" in notices.text()


def test_complete_scenes_without_a_manifest_are_refused(tmp_path):
    root = tmp_path / "d"
    opts = dict(episodes_per_scene=0, workers=1, grids="reconstructed")
    build_dataset(root, BuildOptions(scenes=["FloorPlan402"], **opts))
    (root / "manifest.json").unlink()
    with pytest.raises(ValueError, match=r"1 complete scene folder\(s\) but no manifest.json .*FloorPlan402"):
        build_dataset(root, BuildOptions(scenes=["FloorPlan401"], **opts))


def test_the_build_command_never_exits_0_on_a_folder_data_check_rejects(tmp_path):
    root = tmp_path / "d"
    run = lambda *a: subprocess.run([sys.executable, "-m", "mtnav.cli.main", *a], capture_output=True, text=True)
    args = ("data", "build", "--out", str(root), "--episodes-per-scene", "0", "--workers", "1")
    assert run(*args, "--scenes", "FloorPlan402").returncode == 0
    (root / "FloorPlan402" / "grid.json").write_text("{not json")  # damaged after it was built
    r = run(*args, "--scenes", "FloorPlan401")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "grid.json" in r.stderr and "`mtnav data check` finds 1 error(s)" in r.stderr
