"""The one reader of offline datasets: ours (manifest, compact or dense) and downloaded ``Scene_Data`` folders.

``OfflineDataset(root)`` lists the complete scenes and opens them as ``SceneData``; features come through one
interface whatever the store. Our scenes count as complete only with their ``.complete`` marker (written last
by the build), so an interrupted build never reads as whole; a downloaded scene counts when its files exist.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

from mtnav.constants import ROOM_OFFSET, ROOM_TYPES, room_type_of
from mtnav.offline.compact import COMPACT_FILE, CompactStore, FeatureExpander, read_compact
from mtnav.offline.dense import DETR_FILE, RESNET_FILE, DenseFeatures
from mtnav.offline.episodes import (
    EPISODE_DIR, EPISODE_ROOMS, Episode, Resolution, episode_path, read_episodes, resolve_episodes,
)
from mtnav.offline.errors import DatasetError, ProblemLog
from mtnav.offline.graph import GRAPH_FILE, read_graph
from mtnav.offline.layout import METADATA_FILE, VISIBLE_MAP_FILE, read_metadata_visibility, read_visible_map
from mtnav.offline.manifest import MANIFEST_FILE, Manifest, read_manifest
from mtnav.offline.splits import SPLITS_KEY, check_split, split_of
from mtnav.offline.scene_data import SceneData
from mtnav.offline.store import FeatureStore
from mtnav.offline.verify import check_tables, read_episode_list, twin_error, unlisted_scene_error, verify_scene
from mtnav.perception.features import FeatureTables, scene_salt

COMPLETE_MARKER = ".complete"
FEATURE_TABLES_FILE = "feature_tables.h5"
_MTNAV_ONLY = (COMPLETE_MARKER, COMPACT_FILE)


def scene_sort_key(name: str) -> tuple:
    """The field's order: kitchens, living rooms, bedrooms, bathrooms by number, then RoboTHOR and others."""
    if name.startswith("FloorPlan") and name[9:].isdigit():
        n = int(name[9:])
        room = room_type_of(name) if any(o < n <= o + 30 for o in ROOM_OFFSET.values()) else ""
        return (0, ROOM_TYPES.index(room) if room else 9, n, name)
    return (1, 0, 0, name)


def missing_files(scene_dir: Path) -> list[str]:
    """The required files a scene folder lacks: the graph, a visibility source and one complete feature store."""
    has = lambda name: (scene_dir / name).is_file()  # noqa: E731
    out = [] if has(GRAPH_FILE) else [GRAPH_FILE]
    if not (has(VISIBLE_MAP_FILE) or has(METADATA_FILE)):
        out.append(VISIBLE_MAP_FILE)
    if not has(COMPACT_FILE):
        out += [f for f in (RESNET_FILE, DETR_FILE) if not has(f)]
    return out


def load_features(scene_dir: Path, keys: list[str], tables: FeatureExpander | None,
                  log: ProblemLog | None = None) -> FeatureStore:
    """The scene's feature store: compact when ``features.h5`` is there (needs the tables), else dense."""
    if (scene_dir / COMPACT_FILE).is_file():
        if tables is None:
            raise DatasetError(scene_dir / COMPACT_FILE, "", f"a compact store needs the dataset's "
                               f"{FEATURE_TABLES_FILE} to expand its features")
        return CompactStore(read_compact(scene_dir / COMPACT_FILE, keys, log), tables, scene_salt(scene_dir.name))
    return DenseFeatures.load(scene_dir, keys, log)


def load_scene(scene_dir: str | Path, tables: FeatureExpander | None = None, with_features: bool = True,
               room_type: str = "", log: ProblemLog | None = None) -> SceneData:
    """Read one scene folder into ``SceneData`` (distances and optimal actions by BFS from its graph)."""
    scene_dir = Path(scene_dir)
    space = read_graph(scene_dir / GRAPH_FILE, log)
    if (scene_dir / VISIBLE_MAP_FILE).is_file():
        object_ids, visible = read_visible_map(scene_dir / VISIBLE_MAP_FILE, space.index, log)
    elif (scene_dir / METADATA_FILE).is_file():
        object_ids, visible = read_metadata_visibility(scene_dir / METADATA_FILE, space.index, log)
    else:
        raise DatasetError(scene_dir / VISIBLE_MAP_FILE, "", f"missing file (and no {METADATA_FILE} to use instead)")
    features = load_features(scene_dir, space.keys, tables, log) if with_features else None
    return SceneData.from_space(scene_dir.name, space, object_ids, visible, features=features,
                                room_type=room_type, scene_dir=scene_dir)


def load_feature_tables(path: Path) -> FeatureExpander:
    """The dataset's expansion tables, through the perception layer that defines them."""
    if not path.is_file():
        raise DatasetError(path, "", "missing file: compact datasets keep their expansion tables here")
    try:
        return FeatureTables.load(path)
    except (OSError, KeyError, ValueError) as e:
        raise DatasetError(path, "", f"cannot read the feature tables ({str(e).removeprefix(f'{path}: ')})") from None


def episode_files_at(folder: str | Path, split: str) -> dict[str, Path]:
    """room type → its episode list for ``split`` in ``folder/test_val_split/`` (a dataset) or, where there is no
    such folder, in ``folder`` itself (a download of the field's lists); the JSON form preferred, twins checked
    equal."""
    folder = Path(folder)
    base = folder / EPISODE_DIR if (folder / EPISODE_DIR).is_dir() else folder
    out: dict[str, Path] = {}
    for room in EPISODE_ROOMS:
        js, pkl = (base / episode_path(folder, room, split, ext).name for ext in ("json", "pkl"))
        if js.is_file() and pkl.is_file():
            error = twin_error(js, pkl, read_episodes(pkl), read_episodes(js))
            if error is not None:
                raise error
        if js.is_file() or pkl.is_file():
            out[room] = js if js.is_file() else pkl
    return out


class OfflineDataset:
    """A dataset root: its complete scenes, each opened as ``SceneData`` (a few kept in a cache), and its
    evaluation episode lists. ``tables`` overrides the root's ``feature_tables.h5`` (tests, in-memory builds).

    What ``mtnav data check`` calls an error is refused here with the same message (offline/verify.py): the
    feature tables are checked against the manifest and their seed when first loaded, each scene's files when it
    is first opened, so eval and train (which open their scenes before the first step) stop before they start.
    """

    def __init__(self, root: str | Path, tables: FeatureExpander | None = None, cache_size: int = 4) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(self.root, "", "no such dataset folder")
        self.manifest: Manifest | None = read_manifest(self.root)
        self._tables = tables
        self._cache: OrderedDict[str, SceneData] = OrderedDict()
        self.cache_size = cache_size
        self.scenes: list[str] = []
        self.incomplete: dict[str, str] = {}  # scene → why it is refused
        self._unlisted: set[str] = set()  # complete scenes of ours that the manifest does not list
        self._verified: set[str] = set()  # scenes whose files passed verify_scene
        self._scan()

    def _scan(self) -> None:
        folders = {p.name: p for p in self.root.iterdir() if p.is_dir() and p.name != EPISODE_DIR}
        named = set(self.manifest.scenes) if self.manifest else set()
        candidates = named | {n for n, p in folders.items()
                              if (p / GRAPH_FILE).exists() or any((p / m).exists() for m in _MTNAV_ONLY)}
        self.ours = self.manifest is not None or any(
            (folders[n] / m).exists() for n in candidates if n in folders for m in _MTNAV_ONLY)
        for name in sorted(candidates, key=scene_sort_key):
            d = self.root / name
            lacking = missing_files(d) if d.is_dir() else ["the scene folder"]
            if self.ours and not (d / COMPLETE_MARKER).is_file():
                self.incomplete[name] = f"no {COMPLETE_MARKER} marker (an interrupted build): rebuild the scene"
            elif lacking:
                self.incomplete[name] = f"missing {', '.join(lacking)}"
            else:
                self.scenes.append(name)
                if self.manifest is not None and name not in named:
                    self._unlisted.add(name)

    @property
    def features_kind(self) -> str:
        """'compact' or 'dense' (from the manifest, else from the first scene's files)."""
        if self.manifest:
            return self.manifest.features
        return "compact" if self.scenes and (self.root / self.scenes[0] / COMPACT_FILE).is_file() else "dense"

    @property
    def tables(self) -> FeatureExpander | None:
        """The expansion tables, loaded on first use; None for a dataset without them (dense)."""
        path = self.root / FEATURE_TABLES_FILE
        if self._tables is None and path.is_file():
            tables = load_feature_tables(path)
            check_tables(path, tables, self.manifest)
            self._tables = tables
        return self._tables

    def room_type(self, scene: str) -> str:
        if self.manifest and scene in self.manifest.scenes:
            return self.manifest.scenes[scene]
        try:
            return room_type_of(scene)
        except ValueError:
            return ""

    def room_types(self) -> list[str]:
        """Room types of the complete scenes, in the field's order."""
        present = {self.room_type(s) for s in self.scenes}
        return [r for r in EPISODE_ROOMS if r in present]

    def scenes_of(self, room_types: list[str] | tuple[str, ...] | None = None) -> list[str]:
        return [s for s in self.scenes if room_types is None or self.room_type(s) in room_types]

    def split_scenes(self, split: str) -> list[str]:
        """The complete scenes of a split: as the manifest lists them for data built here, else by the field's
        naming (iTHOR floorplans 1-20 train, odd 21-29 val, even 22-30 test; RoboTHOR Train/Val)."""
        check_split(split)
        listed = self.manifest.build.get(SPLITS_KEY) if self.manifest else None
        if listed is not None:
            wanted = set(listed.get(split, []))
            return [s for s in self.scenes if s in wanted]
        return [s for s in self.scenes if split_of(s) == split]

    def open_scene(self, name: str, with_features: bool = True) -> SceneData:
        """The scene as ``SceneData``; refuses unknown and incomplete scenes with a one-line reason."""
        if name in self._cache and (self._cache[name].features is not None or not with_features):
            self._cache.move_to_end(name)
            return self._cache[name]
        if name in self.incomplete:
            raise DatasetError(self.root / name, "", f"scene {name} is incomplete: {self.incomplete[name]}")
        if name not in self.scenes:
            shown = ", ".join(self.scenes[:5]) + (" …" if len(self.scenes) > 5 else "")
            raise DatasetError(self.root, name, f"no such scene in this dataset (it has {shown or 'none'})")
        if name in self._unlisted:
            raise unlisted_scene_error(self.root / MANIFEST_FILE, name)
        scene = load_scene(self.root / name, self.tables if with_features else None, with_features,
                           self.room_type(name))
        if name not in self._verified:
            recorded = self.manifest.grid_source(name) if self.manifest else None
            verify_scene(self.root / name, scene, self.ours, recorded)
            self._verified.add(name)
        self._cache[name] = scene
        while len(self._cache) > max(self.cache_size, 1):
            self._cache.popitem(last=False)
        return scene

    def episode_files(self, split: str) -> dict[str, Path]:
        """room type → its episode list for a split (the JSON form preferred: no unpickling).

        Where both forms exist they must hold the same episodes, or the results would depend on which one is
        read: twins that differ are refused, with the count of episodes that differ.
        """
        return episode_files_at(self.root, split)

    def episodes(self, split: str, room_types: list[str] | tuple[str, ...] | None = None) -> list[Episode]:
        """The evaluation episodes of a split, room type by room type in the field's order."""
        files = self.episode_files(split)
        rooms = [r for r in EPISODE_ROOMS if r in files] if room_types is None else list(room_types)
        out: list[Episode] = []
        for room in rooms:
            if room not in files:
                raise DatasetError(episode_path(self.root, room, split), "", f"missing file: no {split} episodes "
                                   f"for {room}")
            out += read_episode_list(files[room]) or []
        return out

    def resolve(self, episodes: list[Episode], warn: bool = True) -> Resolution:
        """Snap starts and resolve goals by type against this dataset's scenes (see ``resolve_episodes``)."""
        return resolve_episodes(episodes, lambda s: self.open_scene(s, with_features=False), warn=warn)


__all__ = ["COMPLETE_MARKER", "episode_files_at", "FEATURE_TABLES_FILE", "scene_sort_key", "missing_files", "load_features",
           "load_scene", "load_feature_tables", "OfflineDataset"]
