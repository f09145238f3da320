"""Building a dataset: world → perception → the field's files, one scene at a time, resumable.

A scene is written into its folder file by file (each atomically) and marked ``.complete`` last, so an
interrupted build leaves nothing that reads as complete and a rerun skips the scenes already done. Evaluation
episode lists are drawn after the scenes, from a per-scene seed, so a resumed build draws the same episodes.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from mtnav.constants import ITHOR_SCENES, ROBOTHOR_TRAIN, ROBOTHOR_VAL, ROOM_TYPES, room_type_of, scenes_for_split
from mtnav.errors import DataError, OptionError
from mtnav.fileio import exclusive_lock, remove_stale_temps
from mtnav.offline.compact import CompactFeatures, CompactStore
from mtnav.offline.episodes import EPISODE_DIR, draw_episodes, write_episodes
from mtnav.offline.graph import build_state_space
from mtnav.offline.grid_info import group_reasons, summarize_sources
from mtnav.offline.layout import class_visibility, object_classes
from mtnav.offline.manifest import Manifest, read_manifest, write_manifest
from mtnav.offline.paths import class_distances, optimal_actions
from mtnav.offline.reader import COMPLETE_MARKER, FEATURE_TABLES_FILE, OfflineDataset
from mtnav.offline.scene_data import SceneData
from mtnav.offline.splits import SPLITS_KEY, split_of
from mtnav.offline.writer import DenseArrays, dense_from_store, write_scene
from mtnav.perception.features import FeatureTables, scene_salt
from mtnav.perception.hashing import stable_seed
from mtnav.perception.noise import NoiseModel
from mtnav.perception.perceive import perceive
from mtnav.perception.visibility import VISIBILITY_RULES
from mtnav.processes import die_with_parent
from mtnav.world.grid_sources import GRID_MODES, GridPlan
from mtnav.world.scene import Scene

SOURCES = ("thor", "procedural", "live")
SCENE_GROUPS: dict[str, tuple[str, ...]] = {
    "ithor": ITHOR_SCENES,
    "robothor": ROBOTHOR_TRAIN + ROBOTHOR_VAL,
    "all": ITHOR_SCENES + ROBOTHOR_TRAIN + ROBOTHOR_VAL,
    **{room: tuple(s for s in ITHOR_SCENES if room_type_of(s) == room) for room in ROOM_TYPES},
    **{split: tuple(scenes_for_split(split)) for split in ("train", "val", "test")},
}


@dataclass
class BuildOptions:
    """What to build. ``scenes`` are names or group names (``SCENE_GROUPS``); None = the source's default."""

    source: str = "thor"
    scenes: list[str] | None = None
    seed: int = 0
    reachable: Path | None = None  # thor: {scene: [[x, z], ...]}, used as given (wins over everything)
    grids: str = "auto"  # thor: auto | real | reconstructed (world.grid_sources)
    visibility: str = "capsule"  # the success map's range rule: capsule (the simulator's) | sphere (perception.visibility)
    alfworld: Path | None = None  # thor: the alfworld wheel or an unpacked folder; None = the cache (or download)
    free_cells: Path | None = None  # thor: {scene: [[x, z], ...]} known free (RoboTHOR walls)
    download: bool = True  # thor: may fetch the alfworld wheel into the cache
    dense: bool = False
    count: int = 8  # procedural: scenes per room type
    room_types: tuple[str, ...] | None = None  # procedural
    episodes_per_scene: int = 200
    workers: int | None = None
    weights: Path | None = None  # live: ResNet-18 weights
    detr: Path | None = None  # live: DETR model folder
    noise: NoiseModel = field(default_factory=NoiseModel)

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise OptionError(f"--source: unknown source {self.source!r}; choose one of {', '.join(SOURCES)}")
        if self.seed < 0:
            raise OptionError(f"--seed must be >= 0, got {self.seed}")
        if self.episodes_per_scene < 0:
            raise OptionError("--episodes-per-scene must be >= 0")
        if self.count < 1:
            raise OptionError("--count must be >= 1")
        if self.grids not in GRID_MODES:
            raise OptionError(f"--grids: unknown mode {self.grids!r}; choose one of {', '.join(GRID_MODES)}")
        if self.visibility not in VISIBILITY_RULES:
            raise OptionError(f"--visibility: unknown rule {self.visibility!r}; choose one of "
                              f"{', '.join(VISIBILITY_RULES)}")
        if self.workers is not None and self.workers < 1:
            raise OptionError(f"--workers must be >= 1, got {self.workers}")


@dataclass
class BuildReport:
    root: Path
    built: list[str]
    skipped: list[str]
    episodes: dict[str, int]
    seconds: float
    states: int = 0
    grids: dict[str, dict] = field(default_factory=dict)  # scene -> its grid record (manifest's "grids")

    def summary(self) -> str:
        size = sum(p.stat().st_size for p in self.root.rglob("*") if p.is_file())
        eps = ", ".join(f"{k} {v}" for k, v in sorted(self.episodes.items())) or "none"
        grids = summarize_sources(self.grids) if self.grids else ""
        return (f"{self.root}: built {len(self.built)} scene(s) ({self.states} states), skipped "
                f"{len(self.skipped)} already complete, in {self.seconds:.1f} s; episodes: {eps}; "
                f"{size / 2**20:.1f} MB on disk" + (f"\n{grids}" if grids else ""))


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


def _scene_record(root: Path, name: str) -> dict | None:
    """The grid record a complete scene was written with (its ``.complete`` marker), None if it has none."""
    try:
        info = json.loads((root / name / COMPLETE_MARKER).read_text())
    except (OSError, ValueError):
        return None
    rec = info.get("grid") if isinstance(info, dict) else None
    if isinstance(rec, dict) and isinstance(rec.get("source"), str):
        return rec
    if isinstance(info, dict) and isinstance(info.get("reachable"), str):  # built before records were kept
        return {"source": info["reachable"]}
    return None


def _is_complete(root: Path, name: str) -> bool:
    return (root / name / COMPLETE_MARKER).is_file()


def _legacy_policy(old: Manifest) -> dict:
    """The grid policy of a dataset built before policies were recorded: a reachable file or reconstruction."""
    reach = old.build.get("reachable")
    return {"reachable": None if reach in (None, "reconstructed") else reach, "real": None, "free_cells": None}


VISIBILITY_KEY = "visibility"
LEGACY_VISIBILITY = "sphere"  # what a dataset built before the rule was recorded used


def _visibility(opts: BuildOptions) -> str | None:
    """The range rule this build applies: the live source's visibility is the simulator's own (None)."""
    return None if opts.source == "live" else opts.visibility


def dataset_visibility(manifest: Manifest) -> str | None:
    """The range rule a dataset's success map was built with (the sphere where the manifest predates it)."""
    if manifest.source == "live":
        return None
    return manifest.build.get(VISIBILITY_KEY, LEGACY_VISIBILITY)


def _prepare_root(root: Path, opts: BuildOptions, names: list[str], plan: GridPlan | None = None,
                  todo: list[str] | None = None) -> list[str]:
    """Create the root, its feature tables and manifest; refuse to mix seeds, sources, noise models or grids.
    Returns the order the manifest lists its scenes in (those it listed, then ``names``).

    The manifest lists only scenes that are complete (``_list_built`` adds each as it is built), so a build
    killed at any point never leaves a manifest naming a scene that is not there; scenes an older build listed
    but never finished are dropped from it. A folder whose grids were decided otherwise is refused when scenes are
    to be built into it; when every scene is already complete it is left as it is, with a warning (nothing would
    be mixed)."""
    root.mkdir(parents=True, exist_ok=True)
    old = read_manifest(root)
    noise = opts.noise.to_dict()
    policy = plan.policy() if plan is not None else None
    if old is not None:
        for what, mine, theirs in (("source", opts.source, old.source), ("seed", opts.seed, old.seed),
                                   ("noise model", noise, old.noise),
                                   ("visibility rule", _visibility(opts), dataset_visibility(old))):
            if mine != theirs:
                raise DataError(f"{root}: this dataset was built with {what} {theirs!r}, not {mine!r}; "
                                 "build into another --out folder")
        theirs = old.grid_policy if old.grid_policy is not None else (
            _legacy_policy(old) if opts.source == "thor" else None)
        if policy is not None and theirs is not None and policy != theirs and todo == []:
            warnings.warn(f"{root}: its grids were decided by {json.dumps(theirs)}, not by this build's "
                          f"{json.dumps(policy)}; every scene is complete, so the dataset is used as it is",
                          stacklevel=3)
            return list(old.scenes)
        if policy is not None and theirs is not None and policy != theirs:
            raise ValueError(f"{root}: this dataset's grids were decided by {json.dumps(theirs)}, this build's "
                             f"by {json.dumps(policy)}: one folder never mixes grids; build into another --out "
                             "folder (or give the same --grids/--alfworld/--reachable/--free-cells)")
    _warn_leftovers(root, names)
    tables_path = root / FEATURE_TABLES_FILE
    if not tables_path.exists():  # before the manifest: a manifest never describes a dataset without its tables
        FeatureTables.create(opts.seed, opts.noise).save(tables_path)
    build: dict = {"reachable": str(opts.reachable.name) if opts.reachable else "reconstructed",
                   "episodes_per_scene": opts.episodes_per_scene}
    if _visibility(opts) is not None:
        build[VISIBILITY_KEY] = _visibility(opts)
    if plan is not None:
        build["grids"] = {"mode": plan.mode, "real": plan.real.describe() if plan.real else None,
                          "real_note": plan.real_note}
    built = {n: r for n, r in old.scenes.items() if _is_complete(root, n)} if old is not None else {}
    splits = {k: [n for n in v if n in built] for k, v in old.build.get(SPLITS_KEY, {}).items()} if old else {}
    grids = {n: r for n, r in old.grids.items() if n in built} if old is not None else {}
    write_manifest(root, Manifest(source=opts.source, seed=opts.seed, scenes=built,
                                  features="dense" if opts.dense or opts.source == "live" else "compact",
                                  noise=noise, build={SPLITS_KEY: splits, **build}, grids=grids,
                                  grid_policy=policy))
    order = list(old.scenes) if old is not None else []
    order += [n for n in names if n not in set(order)]
    _list_built(root, opts, names, order)  # the scenes of this build that an earlier one finished
    return order


def _warn_leftovers(root: Path, names: list[str]) -> None:
    """Name the scene folders an interrupted build left unfinished that this build will not finish either."""
    wanted = set(names) | {EPISODE_DIR}
    left = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name not in wanted
                  and not (p / COMPLETE_MARKER).is_file() and any(not f.name.startswith(".") for f in p.iterdir()))
    if left:
        warnings.warn(f"{root}: {len(left)} scene folder(s) left unfinished by an interrupted build, which the "
                      f"dataset does not list: {', '.join(left[:5])}{' ...' if len(left) > 5 else ''}; build "
                      "them with --scenes, or delete them", stacklevel=4)


def _list_built(root: Path, opts: BuildOptions, names: Iterable[str], order: list[str]) -> dict[str, dict]:
    """Add the complete scenes of ``names`` to the manifest (room type, split, grid record), in ``order``, and
    write it (atomically); return their grid records. Called after each scene, so the manifest lists exactly the
    scenes that are built whenever the build stops."""
    manifest = read_manifest(root)
    assert manifest is not None  # _prepare_root wrote it
    before = manifest.to_json()
    splits = manifest.build.setdefault(SPLITS_KEY, {})
    records: dict[str, dict] = {}
    for n in names:
        if not _is_complete(root, n):
            continue
        manifest.scenes.setdefault(n, room_type_of(n))
        if not any(n in v for v in splits.values()):
            splits.setdefault(split_of(n, opts.source), []).append(n)
        rec = _scene_record(root, n)
        if rec is not None:
            records[n] = manifest.grids[n] = rec
    rank = {n: i for i, n in enumerate(order)}
    by_rank = lambda n: rank.get(n, len(rank))  # noqa: E731
    manifest.scenes = {n: manifest.scenes[n] for n in sorted(manifest.scenes, key=by_rank)}
    manifest.build[SPLITS_KEY] = {k: sorted(v, key=by_rank) for k, v in splits.items()}
    if manifest.to_json() != before:
        write_manifest(root, manifest)
    return records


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
    todo = [n for n in names if not _is_complete(root, n)]
    order = _prepare_root(root, opts, names, plan, todo)
    skipped = [n for n in names if n not in todo]
    workers = max(1, min(opts.workers or os.cpu_count() or 1, 8, len(todo) or 1))
    states = 0
    bar = _progress(len(todo), progress, "scenes")
    if workers == 1:
        _worker_init(str(root), opts, plan)
        for name in todo:
            states += _worker_build(name)[1]
            _list_built(root, opts, [name], order)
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
                _list_built(root, opts, [futures[fut]], order)
                bar.update(1)
    bar.close()
    records = _list_built(root, opts, names, order)
    episodes = write_episode_lists(root, names, opts)
    return BuildReport(root, todo, skipped, episodes, time.perf_counter() - t0, states, grids=records)


def write_episode_lists(root: Path, names: Iterable[str], opts: BuildOptions) -> dict[str, int]:
    """Draw the val and test episode lists (pickle and JSON) for every room type with scenes in those splits.

    Each scene's episodes come from its own seed, so the lists do not depend on which scenes were built when. Each
    room type's list is then shuffled (seeded), as the field's lists are: evaluation and validation read the
    *first* N episodes of a list, and a list ordered by scene would make the first 250 cover one or two of its five
    scenes.
    """
    if opts.episodes_per_scene == 0:
        return {}
    ds = OfflineDataset(root)
    counts: dict[str, int] = {}
    for split in ("val", "test"):
        by_room: dict[str, list] = {}
        for name in ds.split_scenes(split):
            data = ds.open_scene(name, with_features=False)
            rng = np.random.default_rng(stable_seed("episodes", opts.seed, name))
            by_room.setdefault(ds.room_type(name), []).extend(draw_episodes(data, opts.episodes_per_scene, rng))
        for room, eps in by_room.items():
            eps = shuffled_episodes(eps, opts.seed, split, room)
            write_episodes(root, room, split, eps)
            counts[f"{room}_{split}"] = len(eps)
    return counts


def shuffled_episodes(episodes: list, seed: int, split: str, room: str) -> list:
    """A room type's episode list in a seeded random order, so that any prefix samples all of its scenes."""
    order = np.random.default_rng(stable_seed("episode-order", seed, split, room)).permutation(len(episodes))
    return [episodes[i] for i in order]


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, unit: str):
    if not enabled or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc="build", dynamic_ncols=True)


__all__ = ["BuildOptions", "BuildReport", "build_dataset", "build_one", "resolve_scenes", "DenseArrays"]
