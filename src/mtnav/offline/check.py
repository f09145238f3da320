"""``mtnav data check DIR``: validate every file of a dataset (ours or downloaded) and list every problem found,
each with its file and key, rather than stopping at the first.

The checks are the readers' own and offline/verify.py's, run with a ``ProblemLog``; the reader that eval and train
use runs the same ones without and refuses the first error, so what this lists as an error is never trained or
evaluated on.
"""

from __future__ import annotations

from pathlib import Path

from mtnav.constants import CLASS_INDEX
from mtnav.fileio import stale_temps
from mtnav.offline.compact import COMPACT_FILE, read_compact
from mtnav.offline.dense import DETR_FILE, RESNET_FILE, check_detr_rows, check_maps, read_detr, read_resnet
from mtnav.offline.episodes import EPISODE_DIR, nearest_state, read_episodes, snap_distance, unsnappable
from mtnav.offline.errors import DatasetError, Problem, ProblemLog
from mtnav.offline.graph import GRAPH_FILE, read_graph
from mtnav.offline.layout import METADATA_FILE, VISIBLE_MAP_FILE, read_metadata_visibility, read_visible_map
from mtnav.offline.manifest import MANIFEST_FILE, Manifest, read_manifest
from mtnav.offline.reader import (
    COMPLETE_MARKER, FEATURE_TABLES_FILE, load_feature_tables, missing_files, scene_sort_key,
)
from mtnav.offline.scene_data import SceneData
from mtnav.offline.verify import (
    check_grid, check_optimal, check_scene_file, check_tables, check_task_data, episode_key, guarded,
    read_episode_list, twin_error, unlisted_scene_error,
)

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
    if (root / FEATURE_TABLES_FILE).is_file() or any((root / n / COMPACT_FILE).exists() for n in folders):
        _check_tables(root / FEATURE_TABLES_FILE, manifest, log)  # the reader checks them wherever they are
    if manifest is not None:
        for n in sorted(folders - set(manifest.scenes), key=scene_sort_key):
            if (root / n / COMPLETE_MARKER).is_file():
                e = unlisted_scene_error(root / MANIFEST_FILE, n)
                log.add(e.path, e.key, e.message)
    for folder in [root, root / EPISODE_DIR] + [root / n for n in sorted(folders)]:
        for tmp in stale_temps(folder):
            log.add(tmp, "", "temporary file of an interrupted write; the next build removes it", "warning")
    scenes: dict[str, SceneData] = {}
    for name in names:
        recorded = manifest.grid_source(name) if manifest is not None else None
        scene = _check_scene(root / name, ours, recorded, log)
        if scene is not None:
            scenes[name] = scene
    if manifest is not None:
        _grid_notes(root, manifest, names, log)
    _check_episodes(root / EPISODE_DIR, scenes, ours, log)
    return log.problems


def _grid_notes(root: Path, manifest: Manifest, names: list[str], log: ProblemLog) -> None:
    """The scenes whose cells were reconstructed instead of real, or carry a note, as warnings."""
    for name in names:
        rec = manifest.grids.get(name)
        if rec is None:
            continue
        if rec.get("fallback"):
            log.add(root / MANIFEST_FILE, f"grids/{name}", "reachable cells reconstructed from geometry, not the "
                    f"real grid: {rec['fallback']}", "warning")
        elif rec.get("note"):
            log.add(root / MANIFEST_FILE, f"grids/{name}", str(rec["note"]), "warning")


def _check_tables(path: Path, manifest: Manifest | None, log: ProblemLog) -> None:
    """The tables load, hold finite values, are the dataset's (seed, noise) and equal a rebuild from them."""
    tables = guarded(log, load_feature_tables, path)
    if tables is not None:
        check_tables(path, tables, manifest, log)


def _check_scene(d: Path, ours: bool, recorded_source: str | None, log: ProblemLog) -> SceneData | None:
    if not d.is_dir():
        log.add(d, "", "scene listed in the manifest has no folder")
        return None
    if ours and not (d / COMPLETE_MARKER).is_file():
        log.add(d / COMPLETE_MARKER, "", "missing: the scene is incomplete (an interrupted build); rebuild it")
    for f in missing_files(d):
        log.add(d / f, "", "missing file")
    check_scene_file(d, recorded_source, log)
    if not (d / GRAPH_FILE).is_file():
        return None
    space = guarded(log, read_graph, d / GRAPH_FILE, log)
    if space is None:
        return None
    check_grid(d, space, ours, log)
    vis = None
    if (d / VISIBLE_MAP_FILE).is_file():
        vis = guarded(log, read_visible_map, d / VISIBLE_MAP_FILE, space.index, log)
    elif (d / METADATA_FILE).is_file():
        vis = guarded(log, read_metadata_visibility, d / METADATA_FILE, space.index, log)
    if vis is None:
        return None
    scene = SceneData.from_space(d.name, space, vis[0], vis[1], scene_dir=d)
    check_optimal(d, scene, ours, log)
    _check_features(d, scene, log)
    return scene


def _check_features(d: Path, scene: SceneData, log: ProblemLog) -> None:
    """Each feature store reads and holds sound values, checked as the reader checks them at open (view codes in
    the vocabulary, finite maps, DETR labels 1..23)."""
    if (d / COMPACT_FILE).is_file():
        store = guarded(log, read_compact, d / COMPACT_FILE, scene.keys, log)
        if store is not None and store.object_ids != scene.object_ids:
            log.add(d / COMPACT_FILE, "object_ids", f"differ from the objects of {VISIBLE_MAP_FILE} "
                    "(detection instances index the store's list)", "warning")
    if (d / RESNET_FILE).is_file():
        got = guarded(log, read_resnet, d / RESNET_FILE, scene.keys, log)
        if got is not None:
            check_maps(d / RESNET_FILE, scene.keys, *got, log)
    if (d / DETR_FILE).is_file():
        got = guarded(log, read_detr, d / DETR_FILE, scene.keys, log)
        if got is not None:
            check_detr_rows(d / DETR_FILE, scene.keys, *got, log)


def _check_episodes(folder: Path, scenes: dict[str, SceneData], ours: bool, log: ProblemLog) -> None:
    if not folder.is_dir():
        log.add(folder, "", "no evaluation episode lists", "warning")
        return
    for path in sorted(folder.iterdir()):
        if path.suffix not in (".pkl", ".json"):
            continue
        episodes = guarded(log, read_episode_list, path, log)
        if not episodes:
            continue
        twin = path.with_suffix(".json")
        if path.suffix == ".pkl" and twin.is_file():
            other = guarded(log, read_episodes, twin)
            error = twin_error(twin, path, episodes, other) if other is not None else None
            if error is not None:
                log.add(error.path, error.key, error.message)
        for i, e in enumerate(episodes):
            key = episode_key(i, e)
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
            check_task_data(path, key, e, scene.object_ids, ours, log)


__all__ = ["check_dataset"]
