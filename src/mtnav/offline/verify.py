"""One rule for damaged data: the cross-file checks of a dataset that ``mtnav data check`` lists and the reader
refuses.

Each check follows the readers' rule (offline/errors.py): handed a ``ProblemLog`` it records every problem and
carries on (``mtnav data check``); without one it raises the first error as a ``DatasetError``, with the same
text. ``OfflineDataset`` runs them once per scene (when it first opens it) and once per dataset (the feature
tables), so eval, train and the Gymnasium env refuse, before they start, exactly the data that check calls broken.
The episode lists are read through ``read_episode_list`` (empty lists, copied stretches, embeddings) and their
``task_data`` checked by ``check_task_data``, by check and by the eval runner (and so a training's validation)
alike. The checks that need only one file live in that file's reader (view codes in ``read_compact``, finite maps and DETR
labels in ``DenseFeatures.load``). Cost, measured on the 2-core machine while it trained: about 10 ms per 1,000
states a scene, a quarter of opening it (reading ``optimal_action.json`` is most of it), so 3 s over all 120
scenes of the default dataset (2 s for the 80 a training opens) and 0.1-0.2 s once for the tables (rebuilt from
their seed to compare).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from mtnav.constants import ACTIONS, TARGET_CLASSES
from mtnav.offline.episodes import SAVN60_SIZE, Episode, episodes_from_records, twin_differences
from mtnav.offline.errors import DatasetError, ProblemLog, report
from mtnav.offline.graph import StateSpace
from mtnav.offline.jsonfile import load_json
from mtnav.offline.layout import GRID_FILE, OPTIMAL_ACTION_FILE, read_grid, read_optimal_actions
from mtnav.offline.manifest import Manifest
from mtnav.offline.paths import actions_consistent
from mtnav.offline.scene_data import SceneData
from mtnav.offline.unpickler import load_pickle
from mtnav.world.scene import SCENE_FILE, Scene

T = TypeVar("T")
# A stretch of this many episodes met twice in one list is a copy: lists are drawn with replacement, so single
# episodes repeat by chance (1-5 % of the field's released val lists, as many in ours), runs of them never do.
REPEAT_RUN = 3


def guarded(log: ProblemLog | None, fn: Callable[..., T], *args: Any) -> T | None:
    """Run a reader: with a ``log``, a whole-file failure becomes one problem and None; without, it raises."""
    if log is None:
        return fn(*args)
    try:
        return fn(*args)
    except DatasetError as e:
        log.add(e.path, e.key, e.message)
        return None


def check_grid(d: Path, space: StateSpace, ours: bool, log: ProblemLog | None) -> None:
    """``grid.json`` reads and holds the position of every state of the graph (ours must have one)."""
    path = d / GRID_FILE
    if not path.is_file():
        if ours:
            report(log, path, "", "missing file")
        return
    grid = guarded(log, read_grid, path, log)
    if grid is None:
        return
    cells = {(round(x, 2), round(z, 2)) for x, z in grid[0].tolist()}
    for x, z in space.cells().tolist():
        if (round(x, 2), round(z, 2)) not in cells:
            report(log, path, f"{x:.2f}|{z:.2f}", "position of graph states is not in grid.json")


def check_optimal(d: Path, scene: SceneData, ours: bool, log: ProblemLog | None) -> None:
    """``optimal_action.json`` reads and agrees with BFS on the graph (ours must have one)."""
    path = d / OPTIMAL_ACTION_FILE
    if not path.is_file():
        if ours:
            report(log, path, "", "missing file")
        return
    recorded = guarded(log, read_optimal_actions, path, scene.index, log)
    if recorded is None:
        return
    skip = np.zeros(len(recorded), dtype=bool)  # classes reported once as wholly missing
    for c in scene.present_classes().tolist():
        if (recorded[c] < 0).all():
            report(log, path, TARGET_CLASSES[c], "class is visible in the scene but has no optimal actions")
            skip[c] = True
    ok = actions_consistent(scene.succ, scene.dist, scene.class_visible, recorded) | skip[:, None]
    for c, s in np.argwhere(~ok).tolist():
        a, dd = int(recorded[c, s]), int(scene.dist[c, s])
        what = "none recorded" if a < 0 else ACTIONS[a]
        report(log, path, f"{scene.keys[s]} / {TARGET_CLASSES[c]}",
               f"optimal action {what} disagrees with BFS (shortest path {dd} nodes)")


def check_scene_file(d: Path, recorded_source: str | None, log: ProblemLog | None) -> None:
    """``scene.json``, where there is one, reads, describes this folder's scene and was built with the grids
    that the manifest records (``recorded_source``, None when it records none)."""
    path = d / SCENE_FILE
    if not path.is_file():
        return
    try:
        desc = Scene.load(path)
    except ValueError as e:
        report(log, path, "", str(e).removeprefix(f"{path}: "))
        return
    if desc.name != d.name:
        report(log, path, "name", f"describes scene {desc.name!r}, the folder is {d.name!r}")
    mine = desc.reachable_source or None
    if recorded_source is not None and mine is not None and mine != recorded_source:
        report(log, path, "reachable_source", f"is {mine!r} but the manifest records {recorded_source!r}: the "
               "scene was built with other grids than the dataset says")


def verify_scene(d: Path, scene: SceneData, ours: bool, recorded_source: str | None,
                 log: ProblemLog | None = None) -> None:
    """Every cross-file check of one scene folder whose graph and visibility have been read into ``scene``."""
    space = StateSpace(scene.keys, scene.poses, scene.succ)
    check_grid(d, space, ours, log)
    check_optimal(d, scene, ours, log)
    check_scene_file(d, recorded_source, log)


def check_tables(path: Path, tables: Any, manifest: Manifest | None, log: ProblemLog | None = None) -> None:
    """The feature tables are the dataset's (its seed and noise model) and equal a rebuild from their seed."""
    if manifest is not None and tables.seed != manifest.seed:
        report(log, path, "seed", f"tables of seed {tables.seed}, the manifest's dataset seed is {manifest.seed}")
    if manifest is not None and manifest.noise and tables.noise.to_dict() != manifest.noise:
        report(log, path, "noise", "tables made with another noise model than the manifest's")
    for line in tables.differences_from_seed():
        name, _, msg = line.partition(": ")
        report(log, path, name, f"{msg}: the file is damaged; delete it and rerun the build, which remakes it")


def episode_key(i: int, e: Episode) -> str:
    """How a problem names an episode: its index in the list and what it is."""
    return f"[{i}] {e.scene} {e.state} {e.goal_object_type}"


def read_episode_list(path: Path, log: ProblemLog | None = None) -> list[Episode] | None:
    """An episode list as ``read_episodes`` reads it, checked as a whole: it holds episodes, each record's
    ``glove_embedding`` (where it has one) is SAVN's 60 finite values, and no stretch of episodes is a copy of
    another (``check_repeats``). None when ``log`` took a whole-file problem."""
    records = guarded(log, _records, path)
    if records is None:
        return None
    episodes = guarded(log, episodes_from_records, records, path)
    if episodes is None:
        return None
    if not episodes:
        report(log, path, "", "holds no episodes")
    for i, (r, e) in enumerate(zip(records, episodes)):
        _check_embedding(path, episode_key(i, e), r.get("glove_embedding"), log)
    check_repeats(path, episodes, log)
    return episodes


def _records(path: Path) -> object:
    if path.suffix == ".pkl":
        return load_pickle(path)
    if path.suffix == ".json":
        return load_json(path)
    raise DatasetError(path, "", "episode lists are .pkl or .json files")


def _check_embedding(path: Path, key: str, value: object, log: ProblemLog | None) -> None:
    """The peers' readers take the goal from ``glove_embedding``: a vector of another length is another goal."""
    if value is None:
        return
    try:
        vec = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        report(log, path, key, f"glove_embedding must be {SAVN60_SIZE} numbers, got {value!r:.60}")
        return
    if vec.size != SAVN60_SIZE:
        report(log, path, key, f"glove_embedding has {vec.size} values, want {SAVN60_SIZE} (SAVN's 60x1 goal "
               "embedding)")
    elif not np.isfinite(vec).all():
        report(log, path, key, "glove_embedding holds NaN or inf")


def twin_error(js: Path, pkl: Path, from_pkl: list[Episode], from_js: list[Episode]) -> DatasetError | None:
    """A JSON list and its pickle twin that disagree: the results would depend on which one is read."""
    diff = twin_differences(from_pkl, from_js)
    if not diff:
        return None
    of = max(len(from_pkl), len(from_js))
    return DatasetError(js, "", f"differs from its twin {pkl.name} in {len(diff)} of {of} episodes (first: "
                        f"[{diff[0]}]); rebuild the lists or delete the stale one")


def check_repeats(path: Path, episodes: list[Episode], log: ProblemLog | None) -> None:
    """No run of ``REPEAT_RUN`` episodes (in lists shorter than twice that: of half the list) occurs twice: a
    list doubled or partly copied, whose episodes the evaluation would count twice."""
    keys = [(e.scene, e.state, e.goal_object_type, e.task_data) for e in episodes]
    at: dict[tuple, list[int]] = {}
    pairs: set[tuple[int, int]] = set()
    for j, k in enumerate(keys):
        pairs.update((i, j) for i in at.get(k, ()))
        at.setdefault(k, []).append(j)
    need = max(1, min(REPEAT_RUN, len(keys) // 2))
    for i, j in sorted(pairs):
        if (i - 1, j - 1) in pairs:
            continue  # inside a run already measured
        n = 1
        while (i + n, j + n) in pairs:
            n += 1
        if n >= need:
            report(log, path, episode_key(j, episodes[j]), f"episodes [{j}..{j + n - 1}] repeat [{i}..{i + n - 1}]: "
                   "a copied stretch of the list, whose episodes the evaluation would count twice")


def check_task_data(path: Path, key: str, episode: Episode, object_ids: list[str], ours: bool,
                    log: ProblemLog | None) -> None:
    """``task_data`` names objects of the scene. In a dataset built here the lists were drawn from these very
    scenes, so an unknown id is damage (an error); in downloaded data it is an older simulator's id, which
    ``resolve`` replaces by the goal type's instances (a warning, for ``mtnav data check`` only)."""
    known = set(object_ids)
    unknown = [o for o in episode.task_data if o not in known]
    if not unknown:
        return
    if ours:
        report(log, path, key, f"objectIds not in the scene: {', '.join(unknown)} (the lists of a dataset built "
               "here name its own objects: the list is damaged or belongs to another dataset)")
    elif log is not None:
        log.add(path, key, f"objectIds not in the scene (resolve goes by type): {', '.join(unknown)}", "warning")


def unlisted_scene_error(manifest_path: Path, name: str) -> DatasetError:
    """A complete scene folder that the manifest does not list: it has no room type or split."""
    return DatasetError(manifest_path, name, "does not list this complete scene (an interrupted build, or two "
                        "builds at once?): it has no room type or split here; rerun `mtnav data build` for it")


__all__ = ["REPEAT_RUN", "guarded", "check_grid", "check_optimal", "check_scene_file", "verify_scene",
           "check_tables", "episode_key", "read_episode_list", "twin_error", "check_repeats", "check_task_data",
           "unlisted_scene_error"]
