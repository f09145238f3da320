"""Building a dataset: world → perception → the field's files, one scene at a time, resumable.

A scene is written into its folder file by file (each atomically) and marked ``.complete`` last, so an
interrupted build leaves nothing that reads as complete and a rerun skips the scenes already done. Evaluation
episode lists are drawn after the scenes, from a per-scene seed, so a resumed build draws the same episodes.
"""

from __future__ import annotations

import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path


from mtnav.constants import ROOM_TYPES, room_type_of
from mtnav.errors import DataError, OptionError
from mtnav.fileio import exclusive_lock, remove_stale_temps
from mtnav.offline.compact import CompactFeatures, CompactStore
from mtnav.offline.graph import build_state_space
from mtnav.offline.grid_info import group_reasons
from mtnav.offline.layout import class_visibility, object_classes
from mtnav.offline.paths import class_distances, optimal_actions
from mtnav.offline.reader import FEATURE_TABLES_FILE
from mtnav.offline.scene_data import SceneData
from mtnav.offline.writer import DenseArrays, dense_from_store, write_scene
from mtnav.perception.features import FeatureTables, scene_salt
from mtnav.perception.perceive import perceive
from mtnav.processes import die_with_parent
from mtnav.world.grid_sources import GridPlan
from mtnav.world.scene import Scene

from mtnav.offline.build_folder import (is_complete, list_built,
                                        prepare_root, progress_bar, write_episode_lists)
from mtnav.offline.build_options import SCENE_GROUPS, BuildOptions, BuildReport

def resolve_scenes(opts: BuildOptions) -> list[str]:
    """The scene names to build, groups expanded, in a stable order, unknown names refused."""
    if opts.source == "procedural":
        from mtnav.constants import procedural_scene

        rooms = opts.room_types or ROOM_TYPES + ("apartment",)
        names = [procedural_scene(r, opts.seed, i) for r in rooms for i in range(opts.count)]
        if opts.scenes:
            unknown = sorted(set(opts.scenes) - set(names))
            if unknown:
                raise OptionError(f"--scenes: not among the procedural scenes of this seed/count: {unknown[:5]}")
            names = [n for n in names if n in set(opts.scenes)]
        return names
    wanted = opts.scenes or ["ithor"]
    known = set(SCENE_GROUPS["all"])
    if opts.source == "live":  # the simulator (or a stand-in) knows its scenes; groups still expand
        known |= {w for w in wanted if w not in SCENE_GROUPS}
    out: list[str] = []
    for w in wanted:
        group = SCENE_GROUPS.get(w, (w,))
        for name in group:
            if name not in known:
                raise OptionError(f"--scenes: unknown scene or group {w!r} (groups: {', '.join(SCENE_GROUPS)})")
            if name not in out:
                out.append(name)
    return out


def _load_world(name: str, opts: BuildOptions, plan: GridPlan | None) -> tuple[Scene, dict]:
    """The scene and the record of where its cells came from."""
    if opts.source == "thor":
        from mtnav.world.grid_sources import scene_with_grid

        return scene_with_grid(name, plan or GridPlan(mode="reconstructed"))
    if opts.source == "procedural":
        from mtnav.world.procedural import generate_scene

        room = room_type_of(name)
        index = int(name.rsplit("_", 1)[1])
        scene = generate_scene(room, opts.seed, index)
        return scene, {"source": scene.reachable_source, "cells": len(scene.reachable)}
    raise ValueError(f"source {opts.source!r} does not load scenes from a description")


def build_one(name: str, root: Path, opts: BuildOptions, plan: GridPlan | None, tables: FeatureTables) -> int:
    """Build and write one scene of a description source (thor, procedural); returns its number of states."""
    scene, record = _load_world(name, opts, plan)
    if scene.reachable is None or not len(scene.reachable):
        raise DataError(f"scene {name}: no reachable cells")
    space = build_state_space(scene.reachable)
    perc = perceive(scene, space.poses, opts.noise, opts.seed, opts.visibility)
    object_ids = [o.object_id for o in scene.objects]
    cls = object_classes(object_ids)
    class_visible = class_visibility(cls, perc.visible)
    dist = class_distances(space.succ, class_visible)
    optimal = optimal_actions(space.succ, dist, class_visible)
    data = SceneData.from_space(name, space, object_ids, perc.visible, object_class=cls,
                                class_visible=class_visible, dist=dist, optimal=optimal, room_type=scene.room_type)
    compact = CompactFeatures(
        view_codes=perc.view_codes, det_offsets=perc.det_offsets, det_label=perc.det_label,
        det_score=perc.det_score, det_box=perc.det_box, det_instance=perc.det_instance,
        object_ids=object_ids, object_types=[o.object_type for o in scene.objects],
    )
    dense = dense_from_store(CompactStore(compact, tables, scene_salt(name))) if opts.dense else None
    write_scene(root / name, data, compact=compact, dense=dense, scene=scene, agent_y=scene.agent_y,
                info={"source": opts.source, "seed": opts.seed, "reachable": scene.reachable_source, "grid": record})
    return len(space.keys)


# Worker processes keep the parsed inputs between scenes.
_WORKER: dict = {}


def _worker_init(root: str, opts: BuildOptions, plan: GridPlan | None, owner: int | None = None) -> None:
    """Load what every scene needs; in a pool worker (``owner`` = the building process) also arrange to exit
    when the build dies, so a killed build leaves no workers behind."""
    if owner is not None:
        die_with_parent(owner)
    _WORKER["root"] = Path(root)
    _WORKER["opts"] = opts
    _WORKER["plan"] = plan
    _WORKER["tables"] = FeatureTables.load(Path(root) / FEATURE_TABLES_FILE)


def _worker_build(name: str) -> tuple[str, int]:
    w = _WORKER
    return name, build_one(name, w["root"], w["opts"], w["plan"], w["tables"])


def plan_for(opts: BuildOptions, names: list[str]) -> GridPlan | None:
    """The build's grid inputs, resolved once (files read; the alfworld wheel found or fetched when iTHOR scenes
    are to be built); None for sources other than thor. Scenes that will fall back are warned about here."""
    if opts.source != "thor":
        return None
    from mtnav.constants import ITHOR_SCENES
    from mtnav.world.grid_sources import ithor_fallbacks, read_grid_plan

    plan = read_grid_plan(opts.grids, opts.reachable, opts.alfworld, opts.free_cells, opts.download,
                          need_real=any(n in ITHOR_SCENES for n in names))
    fallbacks = ithor_fallbacks(plan, names)
    if fallbacks and plan.mode == "real":
        raise ValueError(f"--grids real: {len(fallbacks)} iTHOR scene(s) have no real grid ({group_reasons(fallbacks)});"
                         " use --grids auto to fall back to the reconstruction for them, or give their cells with "
                         "--reachable")
    if fallbacks:
        warnings.warn(f"{len(fallbacks)} iTHOR scene(s) get reconstructed reachable grids instead of the real ones "
                      f"({group_reasons(fallbacks)}); the manifest records which", stacklevel=3)
    return plan



def build_dataset(root: str | Path, opts: BuildOptions | None = None, progress: bool = False) -> BuildReport:
    """Build (or finish building) a dataset at ``root``; complete scenes are skipped.

    The build holds an exclusive lock on ``root``: a second build of the same folder waits for the first, so the
    two never overwrite each other's manifest. Under the lock, temporary files that a killed build left are
    removed (no writer can own them then).
    """
    opts = opts or BuildOptions()
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise OptionError(f"--out {root}: is a file, not a dataset folder")
    t0 = time.perf_counter()
    names = resolve_scenes(opts)
    root.mkdir(parents=True, exist_ok=True)
    with exclusive_lock(root, "another build"):
        _remove_temps(root)
        if opts.source == "live":
            from mtnav.offline.build_live import build_live

            return build_live(root, opts, names, progress)
        return _build_locked(root, opts, names, progress, t0)


def _remove_temps(root: Path) -> int:
    """Temporary files of killed writers in the root, its episode folder and its scene folders."""
    folders = [root] + [p for p in root.iterdir() if p.is_dir()]
    return sum(remove_stale_temps(f) for f in folders)


def _build_locked(root: Path, opts: BuildOptions, names: list[str], progress: bool, t0: float) -> BuildReport:
    plan = plan_for(opts, names)
    todo = [n for n in names if not is_complete(root, n)]
    order = prepare_root(root, opts, names, plan, todo)
    skipped = [n for n in names if n not in todo]
    workers = max(1, min(opts.workers or os.cpu_count() or 1, 8, len(todo) or 1))
    states = 0
    bar = progress_bar(len(todo), progress, "scenes")
    if workers == 1:
        _worker_init(str(root), opts, plan)
        for name in todo:
            states += _worker_build(name)[1]
            list_built(root, opts, [name], order)
            bar.update(1)
    else:
        ctx = get_context("forkserver")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                                 initargs=(str(root), opts, plan, os.getpid())) as pool:
            futures = {pool.submit(_worker_build, n): n for n in todo}
            for fut in as_completed(futures):
                try:
                    states += fut.result()[1]
                except Exception as e:
                    for f in futures:
                        f.cancel()
                    raise type(e)(f"scene {futures[fut]}: {e}") from e
                list_built(root, opts, [futures[fut]], order)
                bar.update(1)
    bar.close()
    records = list_built(root, opts, names, order)
    episodes = write_episode_lists(root, names, opts)
    return BuildReport(root, todo, skipped, episodes, time.perf_counter() - t0, states, grids=records)




__all__ = ["BuildOptions", "BuildReport", "build_dataset", "build_one", "resolve_scenes", "DenseArrays"]
