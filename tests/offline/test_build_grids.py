"""Builds on the real grids: the grid source of each scene in the manifest, fallbacks that say why, refusals."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mtnav.offline.build import BuildOptions, build_dataset
from mtnav.offline.check import check_dataset
from mtnav.offline.manifest import read_manifest
from mtnav.offline.reader import OfflineDataset
from mtnav.viz.scene_map import grid_comparison
from mtnav.viz.topdown import comparison_caption, grid_difference
from mtnav.world.grid_cells import cell_set
from mtnav.world.grid_drift import fit_real_grid
from mtnav.world.reachability import reconstruct_reachable
from mtnav.world.scene import Scene
from mtnav.world.thor import load_thor_scene

pytestmark = pytest.mark.data

REAL, OTHER = "FloorPlan402", "FloorPlan424"


def eroded(cells: np.ndarray) -> np.ndarray:
    """Cells whose 8 neighbours are all in the set: a 'real' layout with the fringe dropped, as alfworld's is."""
    s = cell_set(cells)
    keep = [c for c in s if all((c[0] + a, c[1] + b) in s for a in (-1, 0, 1) for b in (-1, 0, 1))]
    return np.array(sorted(keep), dtype=np.float64) * 0.25


@pytest.fixture(scope="module")
def layout() -> np.ndarray:
    return eroded(reconstruct_reachable(load_thor_scene(REAL, rebuild=False)))


def opts(**kw) -> BuildOptions:
    return BuildOptions(scenes=[REAL, OTHER], episodes_per_scene=0, workers=1, **kw)


def test_real_cells_for_the_scenes_of_the_wheel_and_a_named_fallback_for_the_others(tmp_path, make_wheel, layout):
    wheel = make_wheel({REAL: layout})
    with pytest.warns(UserWarning, match=f"1 iTHOR scene.*{OTHER}: not in {wheel.name}"):
        report = build_dataset(tmp_path / "d", opts(alfworld=wheel))
    manifest = read_manifest(tmp_path / "d")
    _, drift = fit_real_grid(load_thor_scene(REAL, rebuild=False), layout)
    assert manifest.grids[REAL] == {"source": "real:alfworld-9.9", **drift.to_json()}
    assert drift.restored > 0 and drift.real == len(layout)
    assert manifest.grids[OTHER]["source"] == "reconstructed"
    assert manifest.grids[OTHER]["fallback"] == f"not in {wheel.name}"
    assert manifest.grid_policy["real"]["origin"] == wheel.name and len(manifest.grid_policy["real"]["sha256"]) == 64
    assert f"grids: 1 real:alfworld-9.9, 1 reconstructed (fell back to the reconstruction: {OTHER}: not in" \
        in report.summary()
    # The scene holds exactly the fitted cells, and says where they came from.
    desc = OfflineDataset(tmp_path / "d").open_scene(REAL, with_features=False).scene_description()
    assert desc.reachable_source == "real:alfworld-9.9" and len(desc.reachable) == drift.cells
    r = subprocess.run([sys.executable, "-m", "mtnav.cli.main", "data", "check", str(tmp_path / "d")],
                       capture_output=True, text=True)
    assert "grids: 1 real:alfworld-9.9, 1 reconstructed" in r.stdout and f"  reconstructed: {OTHER}\n" in r.stdout
    problems = check_dataset(tmp_path / "d")
    assert [p.severity for p in problems if p.key == f"grids/{OTHER}"] == ["warning"]
    assert not [p for p in problems if p.severity == "error"]
    # The picture draws the real grid against the reconstruction and counts the difference.
    other = grid_comparison(desc)
    assert other.label == "reconstructed"
    _, mine, theirs = grid_difference(desc.reachable, other.cells)
    recon = cell_set(reconstruct_reachable(load_thor_scene(REAL, rebuild=False)))
    assert len(mine) == len(cell_set(desc.reachable) - recon) and len(theirs) == len(recon - cell_set(desc.reachable))
    assert comparison_caption(desc, other).startswith(f"grid: real:alfworld-9.9, {drift.cells} cells; vs reconstructed")


def test_real_mode_refuses_a_scene_without_real_cells(tmp_path, make_wheel, layout):
    with pytest.raises(ValueError, match=f"--grids real: 1 iTHOR scene.*{OTHER}: not in .*--grids auto"):
        build_dataset(tmp_path / "d", opts(alfworld=make_wheel({REAL: layout}), grids="real"))


def test_a_damaged_layout_falls_back_for_its_scene_and_says_so(tmp_path, make_wheel, layout):
    wheel = make_wheel({REAL: layout, OTHER: np.zeros((3, 3))})
    with pytest.warns(UserWarning, match="FloorPlan424-layout.npy: want an \\(n, 2\\)"):
        build_dataset(tmp_path / "d", opts(alfworld=wheel))
    rec = read_manifest(tmp_path / "d").grids[OTHER]
    assert rec["source"] == "reconstructed" and "want an (n, 2)" in rec["fallback"]


def test_no_wheel_and_no_network_falls_back_with_a_warning_and_one_folder_never_mixes_grids(tmp_path, make_wheel,
                                                                                             layout):
    root = tmp_path / "d"
    with pytest.warns(UserWarning, match="2 iTHOR scene.*downloads are off"):
        build_dataset(root, opts())
    manifest = read_manifest(root)
    assert {r["source"] for r in manifest.grids.values()} == {"reconstructed"}
    assert "downloads are off" in manifest.build["grids"]["real_note"] and manifest.grid_policy["real"] is None
    # One more scene into the same folder, with real grids now available: refused, not half real, half rebuilt.
    more = BuildOptions(scenes=[REAL, OTHER, "FloorPlan403"], episodes_per_scene=0, workers=1,
                        alfworld=make_wheel({REAL: layout}))
    with pytest.warns(UserWarning, match=OTHER), pytest.raises(ValueError, match="never mixes grids"):
        build_dataset(root, more)
    assert not (root / "FloorPlan403").exists()
    # --grids reconstructed is the same policy as the fallback: accepted (nothing to build).
    assert build_dataset(root, opts(grids="reconstructed")).built == []
    # With every scene complete there is nothing to mix: the folder is used as it is, with a warning.
    before = (root / "manifest.json").read_bytes()
    with pytest.warns(UserWarning, match="used as it is"):
        done = build_dataset(root, BuildOptions(scenes=[REAL], episodes_per_scene=0, workers=1,
                                                alfworld=make_wheel({REAL: layout}, name="again.whl")))
    assert done.built == [] and (root / "manifest.json").read_bytes() == before


def test_a_grid_file_wins_over_the_wheel(tmp_path, make_wheel, layout):
    grid = tmp_path / "mine.json"
    grid.write_text(json.dumps({REAL: layout.tolist(), OTHER: [[0.0, 0.0]]}))
    build_dataset(tmp_path / "d", opts(alfworld=make_wheel({REAL: layout}), reachable=grid))
    grids = read_manifest(tmp_path / "d").grids
    assert grids[REAL] == {"source": "file:mine.json", "cells": len(layout)}
    assert grids[OTHER]["source"] == "file:mine.json"


def test_check_names_a_scene_built_with_other_grids_than_the_manifest_says(tmp_path):
    root = tmp_path / "d"
    build_dataset(root, opts(grids="reconstructed"))
    path = root / REAL / "scene.json"
    desc = Scene.load(path)
    desc.reachable_source = "real:alfworld-0.4.2"
    desc.save(path)
    bad = [p for p in check_dataset(root) if p.key == "reachable_source"]
    assert len(bad) == 1 and bad[0].severity == "error" and "manifest records 'reconstructed'" in bad[0].message


def test_cli_build_check_and_show_say_where_the_grids_came_from(tmp_path, make_wheel, layout):
    wheel = make_wheel({REAL: layout})
    run = lambda *a: subprocess.run([sys.executable, "-m", "mtnav.cli.main", *a], capture_output=True, text=True)
    root = tmp_path / "cli"
    r = run("data", "build", "--out", str(root), "--scenes", REAL, "--episodes-per-scene", "0", "--workers", "1",
            "--alfworld", str(wheel))
    assert r.returncode == 0, r.stderr
    assert "grids: 1 real:alfworld-9.9" in r.stdout
    r = run("data", "check", str(root))
    assert r.returncode == 0 and "grids: 1 real:alfworld-9.9" in r.stdout
    png = tmp_path / "map.png"
    r = run("data", "show", str(root), REAL, "--out", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = run("data", "build", "--out", str(tmp_path / "x"), "--scenes", REAL, "--grids", "real", "--no-download")
    assert r.returncode != 0 and "--grids real: no real grids" in r.stderr and "Traceback" not in r.stderr


def test_robothor_gets_walls_from_known_free_cells(tmp_path, shared_thor):
    free = shared_thor / "reachable" / "robothor.json"
    scene = "FloorPlan_Val1_1"
    with_cells = build_dataset(tmp_path / "w", BuildOptions(scenes=[scene], episodes_per_scene=0, workers=1,
                                                            free_cells=free))
    rec = with_cells.grids[scene]
    assert rec["source"] == "reconstructed+walls:robothor.json" and rec["walls"] > 0
    known = cell_set(np.array(json.loads(free.read_text())[scene]))
    desc = OfflineDataset(tmp_path / "w").open_scene(scene, with_features=False).scene_description()
    assert known <= cell_set(desc.reachable) and sum(o.object_type == "Wall" for o in desc.objects) == rec["walls"]
    plain = build_dataset(tmp_path / "p", BuildOptions(scenes=[scene], episodes_per_scene=0, workers=1))
    assert plain.grids[scene]["source"] == "reconstructed" and "no interior walls" in plain.grids[scene]["note"]
    assert any("no interior walls" in p.message for p in check_dataset(tmp_path / "p"))
