"""``mtnav data check DIR``: validate every file of a dataset (ours or downloaded) and list every problem found,
each with its file and key, rather than stopping at the first."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mtnav.constants import ACTIONS, CLASS_INDEX, TARGET_CLASSES
from mtnav.contracts import DETR_LABEL_COL
from mtnav.fileio import stale_temps
from mtnav.offline.compact import COMPACT_FILE, read_compact
from mtnav.offline.dense import DETR_FILE, RESNET_FILE, RESNET_SIZE, read_detr, read_resnet
from mtnav.offline.episodes import (
    EPISODE_DIR, nearest_state, read_episodes, snap_distance, twin_differences, unsnappable,
)
from mtnav.offline.errors import DatasetError, Problem, ProblemLog
from mtnav.offline.graph import GRAPH_FILE, read_graph
from mtnav.offline.layout import (
    GRID_FILE, METADATA_FILE, OPTIMAL_ACTION_FILE, VISIBLE_MAP_FILE, read_grid, read_metadata_visibility,
    read_optimal_actions, read_visible_map,
)
from mtnav.offline.grid_info import scene_json_source
from mtnav.offline.manifest import MANIFEST_FILE, Manifest, read_manifest
from mtnav.offline.paths import actions_consistent
from mtnav.offline.reader import (
    COMPLETE_MARKER, FEATURE_TABLES_FILE, load_feature_tables, missing_files, scene_sort_key,
)
from mtnav.offline.scene_data import SceneData
from mtnav.perception.features import FeatureTables
from mtnav.perception.vocabulary import N_CODES
from mtnav.world.scene import SCENE_FILE, Scene

_KNOWN = (GRAPH_FILE, VISIBLE_MAP_FILE, METADATA_FILE, COMPACT_FILE, RESNET_FILE, DETR_FILE, COMPLETE_MARKER)


def check_dataset(root: str | Path) -> list[Problem]:
    """Every problem of the dataset at ``root`` (errors and warnings); an empty list means it is sound."""
    root = Path(root)
    log = ProblemLog()
    if not root.is_dir():
        log.add(root, "", "no such dataset folder")
        return log.problems
    manifest = None
    try:
        manifest = read_manifest(root)
    except DatasetError as e:
        log.add(e.path, e.key, e.message)
    folders = {p.name for p in root.iterdir() if p.is_dir() and p.name != EPISODE_DIR
               and any((p / f).exists() for f in _KNOWN)}
    names = sorted(folders | set(manifest.scenes if manifest else ()), key=scene_sort_key)
    ours = manifest is not None or any((root / n / m).exists()
                                       for n in folders for m in (COMPLETE_MARKER, COMPACT_FILE))
    if not names:
        log.add(root, "", "no scene folders (none holds a graph.json)")
    if any((root / n / COMPACT_FILE).exists() for n in folders):
        _check_tables(root / FEATURE_TABLES_FILE, manifest, log)
    if manifest is not None:
        for n in sorted(folders - set(manifest.scenes), key=scene_sort_key):
            if (root / n / COMPLETE_MARKER).is_file():
                log.add(root / MANIFEST_FILE, n, "does not list this complete scene (two builds at once?): it has "
                        "no room type or split here; rerun `mtnav data build` for it")
    for folder in [root, root / EPISODE_DIR] + [root / n for n in sorted(folders)]:
        for tmp in stale_temps(folder):
            log.add(tmp, "", "temporary file of an interrupted write; the next build removes it", "warning")
    scenes: dict[str, SceneData] = {}
    for name in names:
        scene = _check_scene(root / name, ours, log)
        if scene is not None:
            scenes[name] = scene
    if manifest is not None:
        _check_grid_sources(root, manifest, names, log)
    _check_episodes(root / EPISODE_DIR, scenes, log)
    return log.problems


def _check_grid_sources(root: Path, manifest: Manifest, names: list[str], log: ProblemLog) -> None:
    """The manifest's grid record of each scene agrees with the scene's own file; fallbacks are named."""
    for name in names:
        rec = manifest.grids.get(name)
        if rec is None:
            continue
        mine = scene_json_source(root / name)
        if mine is not None and mine != rec["source"]:
            log.add(root / name / SCENE_FILE, "reachable_source", f"is {mine!r} but the manifest records "
                    f"{rec['source']!r}: the scene was built with other grids than the dataset says")
        if rec.get("fallback"):
            log.add(root / MANIFEST_FILE, f"grids/{name}", "reachable cells reconstructed from geometry, not the "
                    f"real grid: {rec['fallback']}", "warning")
        elif rec.get("note"):
            log.add(root / MANIFEST_FILE, f"grids/{name}", str(rec["note"]), "warning")


def _check_tables(path: Path, manifest: Manifest | None, log: ProblemLog) -> None:
    """The tables load, hold finite values, are the dataset's (seed, noise) and equal a rebuild from them."""
    try:
        tables = load_feature_tables(path)
    except DatasetError as e:
        log.add(e.path, e.key, e.message)
        return
    assert isinstance(tables, FeatureTables)  # what load_feature_tables reads
    if manifest is not None and tables.seed != manifest.seed:
        log.add(path, "seed", f"tables of seed {tables.seed}, the manifest's dataset seed is {manifest.seed}")
    if manifest is not None and manifest.noise and tables.noise.to_dict() != manifest.noise:
        log.add(path, "noise", "tables made with another noise model than the manifest's")
    for line in tables.differences_from_seed():
        name, _, msg = line.partition(": ")
        log.add(path, name, f"{msg}: the file is damaged; delete it and rerun the build, which remakes it")


def _guard(log: ProblemLog, fn, *args):
    """Run a reader that reports into ``log``; a whole-file failure becomes one problem and None."""
    try:
        return fn(*args)
    except DatasetError as e:
        log.add(e.path, e.key, e.message)
        return None


def _check_scene(d: Path, ours: bool, log: ProblemLog) -> SceneData | None:
    if not d.is_dir():
        log.add(d, "", "scene listed in the manifest has no folder")
        return None
    if ours and not (d / COMPLETE_MARKER).is_file():
        log.add(d / COMPLETE_MARKER, "", "missing: the scene is incomplete (an interrupted build); rebuild it")
    for f in missing_files(d):
        log.add(d / f, "", "missing file")
    if not (d / GRAPH_FILE).is_file():
        return None
    space = _guard(log, read_graph, d / GRAPH_FILE, log)
    if space is None:
        return None
    if (d / GRID_FILE).is_file():
        grid = _guard(log, read_grid, d / GRID_FILE, log)
        if grid is not None:
            cells = {(round(x, 2), round(z, 2)) for x, z in grid[0].tolist()}
            for x, z in space.cells().tolist():
                if (round(x, 2), round(z, 2)) not in cells:
                    log.add(d / GRID_FILE, f"{x:.2f}|{z:.2f}", "position of graph states is not in grid.json")
    elif ours:
        log.add(d / GRID_FILE, "", "missing file")
    vis = None
    if (d / VISIBLE_MAP_FILE).is_file():
        vis = _guard(log, read_visible_map, d / VISIBLE_MAP_FILE, space.index, log)
    elif (d / METADATA_FILE).is_file():
        vis = _guard(log, read_metadata_visibility, d / METADATA_FILE, space.index, log)
    if vis is None:
        return None
    scene = SceneData.from_space(d.name, space, vis[0], vis[1], scene_dir=d)
    if (d / OPTIMAL_ACTION_FILE).is_file():
        _check_optimal(d / OPTIMAL_ACTION_FILE, scene, log)
    elif ours:
        log.add(d / OPTIMAL_ACTION_FILE, "", "missing file")
    _check_features(d, scene, log)
    if (d / SCENE_FILE).is_file():
        try:
            desc = Scene.load(d / SCENE_FILE)
            if desc.name != d.name:
                log.add(d / SCENE_FILE, "name", f"describes scene {desc.name!r}, the folder is {d.name!r}")
        except ValueError as e:
            log.add(d / SCENE_FILE, "", str(e).removeprefix(f"{d / SCENE_FILE}: "))
    return scene


def _check_optimal(path: Path, scene: SceneData, log: ProblemLog) -> None:
    recorded = _guard(log, read_optimal_actions, path, scene.index, log)
    if recorded is None:
        return
    skip = np.zeros(len(recorded), dtype=bool)  # classes reported once as wholly missing
    for c in scene.present_classes().tolist():
        if (recorded[c] < 0).all():
            log.add(path, TARGET_CLASSES[c], "class is visible in the scene but has no optimal actions")
            skip[c] = True
    ok = actions_consistent(scene.succ, scene.dist, scene.class_visible, recorded) | skip[:, None]
    for c, s in np.argwhere(~ok).tolist():
        a, dd = int(recorded[c, s]), int(scene.dist[c, s])
        what = "none recorded" if a < 0 else ACTIONS[a]
        log.add(path, f"{scene.keys[s]} / {TARGET_CLASSES[c]}",
                f"optimal action {what} disagrees with BFS (shortest path {dd} nodes)")


def _check_features(d: Path, scene: SceneData, log: ProblemLog) -> None:
    if (d / COMPACT_FILE).is_file():
        store = _guard(log, read_compact, d / COMPACT_FILE, scene.keys, log)
        if store is not None:
            if len(store) and int(store.view_codes.max()) >= N_CODES:
                bad = np.flatnonzero((store.view_codes >= N_CODES).any(axis=1))
                for s in bad.tolist():
                    log.add(d / COMPACT_FILE, scene.keys[s], f"view code outside the vocabulary (< {N_CODES})")
            if store.object_ids != scene.object_ids:
                log.add(d / COMPACT_FILE, "object_ids", f"differ from the objects of {VISIBLE_MAP_FILE} "
                        "(detection instances index the store's list)", "warning")
    if (d / RESNET_FILE).is_file():
        got = _guard(log, read_resnet, d / RESNET_FILE, scene.keys, log)
        if got is not None:
            flat, starts = got
            for s, st in enumerate(starts.tolist()):  # one state at a time: a mapped file is never copied whole
                if not np.isfinite(flat[st:st + RESNET_SIZE]).all():
                    log.add(d / RESNET_FILE, scene.keys[s], "non-finite values (NaN or inf) in the feature map")
    if (d / DETR_FILE).is_file():
        got = _guard(log, read_detr, d / DETR_FILE, scene.keys, log)
        if got is not None:
            offsets, rows = got
            label = rows[:, DETR_LABEL_COL]
            bad = ~np.isfinite(rows).all(axis=1) | (label != np.rint(label)) | (label < 1) | (label > 23)
            for s in np.unique(np.searchsorted(offsets, np.flatnonzero(bad), side="right") - 1).tolist():
                log.add(d / DETR_FILE, scene.keys[s], "rows with a label outside 1..23 or non-finite values")


def _check_episodes(folder: Path, scenes: dict[str, SceneData], log: ProblemLog) -> None:
    if not folder.is_dir():
        log.add(folder, "", "no evaluation episode lists", "warning")
        return
    for path in sorted(folder.iterdir()):
        if path.suffix not in (".pkl", ".json"):
            continue
        episodes = _guard(log, read_episodes, path)
        if episodes is None:
            continue
        if not episodes:
            log.add(path, "", "holds no episodes")
            continue
        twin = path.with_suffix(".json")
        if path.suffix == ".pkl" and twin.is_file():
            other = _guard(log, read_episodes, twin)
            diff = twin_differences(episodes, other) if other is not None else []
            if diff:
                log.add(twin, "", f"differs from {path.name} in {len(diff)} of {max(len(episodes), len(other))} "
                        f"episodes (first: [{diff[0]}]); the evaluation refuses such twins")
        for i, e in enumerate(episodes):
            key = f"[{i}] {e.scene} {e.state} {e.goal_object_type}"
            scene = scenes.get(e.scene)
            if scene is None:
                log.add(path, key, f"scene {e.scene} is not a readable scene of this dataset")
                continue
            c = CLASS_INDEX[e.goal_object_type]
            if not scene.class_visible[:, c].any():
                log.add(path, key, f"no state of {e.scene} sees a {e.goal_object_type}")
            elif e.state not in scene.index:
                s = nearest_state(scene, e.state, c)
                if s < 0:
                    log.add(path, key, f"{unsnappable(scene, e.state, c)}: the evaluation skips it")
                else:
                    log.add(path, key, f"start state not in the graph; resolve snaps it to {scene.keys[s]} "
                            f"({snap_distance(scene, e.state, s):.2f} m away)", "warning")
            elif scene.dist[c, scene.index[e.state]] < 1:
                log.add(path, key, "the goal cannot be reached from the start state")
            unknown = [o for o in e.task_data if o not in scene.object_ids]
            if unknown:
                log.add(path, key, f"objectIds not in the scene (resolve goes by type): {', '.join(unknown)}",
                        "warning")


__all__ = ["check_dataset"]
