"""The folder a build writes into: its manifest, which lists only complete scenes, and its episode lists.

Shared by both builders (:mod:`mtnav.offline.build`, :mod:`mtnav.offline.build_live`). The manifest is written
before any scene and updated after each one, so a build killed at any point leaves a manifest that names only
scenes that are there; a folder never mixes seeds, sources, noise models, visibility rules or grids.
"""

from __future__ import annotations

import json
import logging
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from mtnav.constants import room_type_of
from mtnav.errors import DataError
from mtnav.offline.build_options import BuildOptions
from mtnav.offline.episodes import EPISODE_DIR, draw_episodes, write_episodes
from mtnav.offline.manifest import Manifest, read_manifest, write_manifest
from mtnav.offline.reader import COMPLETE_MARKER, FEATURE_TABLES_FILE, OfflineDataset, scene_sort_key
from mtnav.offline.splits import SPLITS_KEY, split_of
from mtnav.perception.features import FeatureTables
from mtnav.perception.hashing import stable_seed
from mtnav.world.grid_sources import GridPlan

log = logging.getLogger(__name__)


def scene_record(root: Path, name: str) -> dict | None:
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


def is_complete(root: Path, name: str) -> bool:
    return (root / name / COMPLETE_MARKER).is_file()


def legacy_policy(old: Manifest) -> dict:
    """The grid policy of a dataset built before policies were recorded: a reachable file or reconstruction."""
    reach = old.build.get("reachable")
    return {"reachable": None if reach in (None, "reconstructed") else reach, "real": None, "free_cells": None}


VISIBILITY_KEY = "visibility"
LEGACY_VISIBILITY = "sphere"  # what a dataset built before the rule was recorded used


def build_visibility(opts: BuildOptions) -> str | None:
    """The range rule this build applies: the live source's visibility is the simulator's own (None)."""
    return None if opts.source == "live" else opts.visibility


def dataset_visibility(manifest: Manifest) -> str | None:
    """The range rule a dataset's success map was built with (the sphere where the manifest predates it)."""
    if manifest.source == "live":
        return None
    return manifest.build.get(VISIBILITY_KEY, LEGACY_VISIBILITY)


def prepare_root(root: Path, opts: BuildOptions, names: list[str], plan: GridPlan | None = None,
                  todo: list[str] | None = None) -> list[str]:
    """Create the root, its feature tables and manifest; refuse to mix seeds, sources, noise models or grids.
    Returns the order the manifest lists its scenes in (those it listed, then ``names``).

    The manifest lists only scenes that are complete (``list_built`` adds each as it is built), so a build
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
                                   ("visibility rule", build_visibility(opts), dataset_visibility(old))):
            if mine != theirs:
                raise DataError(f"{root}: this dataset was built with {what} {theirs!r}, not {mine!r}; "
                                 "build into another --out folder")
        theirs = old.grid_policy if old.grid_policy is not None else (
            legacy_policy(old) if opts.source == "thor" else None)
        if policy is not None and theirs is not None and policy != theirs and todo == []:
            warnings.warn(f"{root}: its grids were decided by {json.dumps(theirs)}, not by this build's "
                          f"{json.dumps(policy)}; every scene is complete, so the dataset is used as it is",
                          stacklevel=3)
            return list(old.scenes)
        if policy is not None and theirs is not None and policy != theirs:
            raise ValueError(f"{root}: this dataset's grids were decided by {json.dumps(theirs)}, this build's "
                             f"by {json.dumps(policy)}: one folder never mixes grids; build into another --out "
                             "folder (or give the same --grids/--alfworld/--reachable/--free-cells)")
    warn_leftovers(root, names)
    tables_path = root / FEATURE_TABLES_FILE
    if not tables_path.exists():  # before the manifest: a manifest never describes a dataset without its tables
        FeatureTables.create(opts.seed, opts.noise).save(tables_path)
    build: dict = {"reachable": str(opts.reachable.name) if opts.reachable else "reconstructed",
                   "episodes_per_scene": opts.episodes_per_scene}
    if build_visibility(opts) is not None:
        build[VISIBILITY_KEY] = build_visibility(opts)
    if plan is not None:
        build["grids"] = {"mode": plan.mode, "real": plan.real.describe() if plan.real else None,
                          "real_note": plan.real_note}
    built = {n: r for n, r in old.scenes.items() if is_complete(root, n)} if old is not None else {}
    splits = {k: [n for n in v if n in built] for k, v in old.build.get(SPLITS_KEY, {}).items()} if old else {}
    grids = {n: r for n, r in old.grids.items() if n in built} if old is not None else {}
    write_manifest(root, Manifest(source=opts.source, seed=opts.seed, scenes=built,
                                  features="dense" if opts.dense or opts.source == "live" else "compact",
                                  noise=noise, build={SPLITS_KEY: splits, **build}, grids=grids,
                                  grid_policy=policy))
    adopted = unlisted_complete(root, set(built) | set(names))
    if adopted and old is None:
        raise DataError(f"{root}: holds {len(adopted)} complete scene folder(s) but no manifest.json saying how they "
                        f"were built ({', '.join(adopted[:5])}{' ...' if len(adopted) > 5 else ''}); build into "
                        "another --out folder, or remove them")
    if adopted:
        log.warning("%s: %d complete scene(s) that an interrupted build left unlisted are listed now: %s%s", root,
                    len(adopted), ", ".join(adopted[:5]), " ..." if len(adopted) > 5 else "")
    order = list(old.scenes) if old is not None else []
    order += [n for n in [*names, *adopted] if n not in set(order)]
    list_built(root, opts, [*names, *adopted], order)  # the scenes of this build that an earlier one finished
    return order


def unlisted_complete(root: Path, listed: set[str]) -> list[str]:
    """Complete scene folders of ``root`` outside ``listed``: what a build killed between finishing a scene (in a
    worker) and listing it (in the parent) leaves. The manifest they were built under is this folder's own (it is
    written before any scene), so the next build adopts them."""
    found = [p.name for p in root.iterdir() if p.is_dir() and p.name != EPISODE_DIR and p.name not in listed
             and is_complete(root, p.name)]
    return sorted(found, key=scene_sort_key)


def warn_leftovers(root: Path, names: list[str]) -> None:
    """Name the scene folders an interrupted build left unfinished that this build will not finish either."""
    wanted = set(names) | {EPISODE_DIR}
    left = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name not in wanted
                  and not (p / COMPLETE_MARKER).is_file() and any(not f.name.startswith(".") for f in p.iterdir()))
    if left:
        warnings.warn(f"{root}: {len(left)} scene folder(s) left unfinished by an interrupted build, which the "
                      f"dataset does not list: {', '.join(left[:5])}{' ...' if len(left) > 5 else ''}; build "
                      "them with --scenes, or delete them", stacklevel=4)


def list_built(root: Path, opts: BuildOptions, names: Iterable[str], order: list[str]) -> dict[str, dict]:
    """Add the complete scenes of ``names`` to the manifest (room type, split, grid record), in ``order``, and
    write it (atomically); return their grid records. Called after each scene, so the manifest lists exactly the
    scenes that are built whenever the build stops."""
    manifest = read_manifest(root)
    assert manifest is not None  # prepare_root wrote it
    before = manifest.to_json()
    splits = manifest.build.setdefault(SPLITS_KEY, {})
    records: dict[str, dict] = {}
    for n in names:
        if not is_complete(root, n):
            continue
        manifest.scenes.setdefault(n, room_type_of(n))
        if not any(n in v for v in splits.values()):
            splits.setdefault(split_of(n, opts.source), []).append(n)
        rec = scene_record(root, n)
        if rec is not None:
            records[n] = manifest.grids[n] = rec
    rank = {n: i for i, n in enumerate(order)}
    by_rank = lambda n: rank.get(n, len(rank))  # noqa: E731
    manifest.scenes = {n: manifest.scenes[n] for n in sorted(manifest.scenes, key=by_rank)}
    manifest.build[SPLITS_KEY] = {k: sorted(v, key=by_rank) for k, v in splits.items()}
    if manifest.to_json() != before:
        write_manifest(root, manifest)
    return records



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


def progress_bar(total: int, enabled: bool, unit: str):
    if not enabled or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc="build", dynamic_ncols=True)


__all__ = ["VISIBILITY_KEY", "LEGACY_VISIBILITY", "build_visibility", "dataset_visibility", "is_complete",
           "list_built", "prepare_root", "unlisted_complete", "progress_bar", "scene_record", "shuffled_episodes", "write_episode_lists"]
