"""Building from the simulator (``--source live``): crawl each scene, write the field's dense files.

The crawl gives the real reachable grid, MoveAhead successors, AI2-THOR's own visibility flags and the rendered
frames' ResNet-18/DETR features; the result is written in exactly the layout a downloaded ``Scene_Data`` has,
plus scene.json and the manifest. Without weight files, the compact perception of ``thor`` is used for features
(a crawl then contributes the grid, the graph and the visibility).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mtnav.errors import OptionError
from mtnav.offline.compact import CompactFeatures
from mtnav.offline.graph import StateSpace
from mtnav.offline.keys import state_key
from mtnav.offline.layout import class_visibility, object_classes
from mtnav.offline.paths import class_distances, optimal_actions
from mtnav.offline.reader import COMPLETE_MARKER
from mtnav.offline.scene_data import SceneData
from mtnav.offline.writer import DenseArrays, write_scene
from mtnav.world.live import LiveCrawl, crawl_scene


def crawl_to_scene_data(crawl: LiveCrawl) -> SceneData:
    """The crawl's states as ``SceneData`` with BFS distances and optimal actions."""
    name = crawl.scene.name
    space = StateSpace([state_key(*p) for p in crawl.poses], np.asarray(crawl.poses, np.float32),
                       np.asarray(crawl.succ, np.int32))
    ids = crawl.object_ids
    cls = object_classes(ids)
    cv = class_visibility(cls, crawl.visible)
    dist = class_distances(space.succ, cv)
    return SceneData.from_space(name, space, ids, crawl.visible, object_class=cls, class_visible=cv, dist=dist,
                                optimal=optimal_actions(space.succ, dist, cv), room_type=crawl.scene.room_type)


def write_crawl(root: Path, crawl: LiveCrawl, compact: CompactFeatures | None = None) -> int:
    """Write one crawled scene; dense files when the crawl extracted features, else the given compact store."""
    data = crawl_to_scene_data(crawl)
    dense = None
    if crawl.resnet is not None and crawl.detr is not None:
        offsets = np.concatenate([[0], np.cumsum([len(r) for r in crawl.detr])]).astype(np.int64)
        rows = np.concatenate(crawl.detr).astype(np.float32) if crawl.detr else np.zeros((0, 264), np.float32)
        dense = DenseArrays(np.asarray(crawl.resnet, np.float32), offsets, rows)
    if dense is None and compact is None:
        raise OptionError(f"scene {crawl.scene.name}: the crawl has no ResNet and DETR features; give --weights "
                         "and --detr (or build without --source live)")
    write_scene(root / crawl.scene.name, data, compact=compact, dense=dense, scene=crawl.scene,
                agent_y=crawl.scene.agent_y, info={"source": "live", "moves": crawl.moves, "notes": crawl.notes})
    return len(data.keys)


def make_extractor(weights: Path | None, detr: Path | None) -> Any:
    if weights is None or detr is None:
        raise OptionError("--source live needs --weights (a ResNet-18 file in torchvision's layout) and --detr (a "
                         "DETR model folder in the transformers layout); nothing is ever downloaded")
    from mtnav.perception.extractors import LiveFeatureExtractor, TransformersDetr
    from mtnav.perception.resnet18 import ResNet18Extractor

    return LiveFeatureExtractor(resnet=ResNet18Extractor.from_file(weights), detr=TransformersDetr(detr))


def build_live(root: Path, opts: Any, names: list[str], progress: bool, controller: Any = None,
               extractor: Any = None):
    """Crawl and write ``names``; ``controller`` defaults to a real ai2thor Controller (needs the extra)."""
    from mtnav.offline.build_folder import list_built, prepare_root, progress_bar, write_episode_lists
    from mtnav.offline.build_options import BuildReport
    from mtnav.world.live import make_controller

    t0 = time.perf_counter()
    extractor = extractor if extractor is not None else make_extractor(opts.weights, opts.detr)
    controller = controller if controller is not None else make_controller()
    order = prepare_root(root, opts, names)
    todo = [n for n in names if not (root / n / COMPLETE_MARKER).is_file()]
    bar = progress_bar(len(todo), progress, "scenes")
    states = 0
    for name in todo:
        states += write_crawl(root, crawl_scene(controller, name, extractor=extractor))
        list_built(root, opts, [name], order)  # the manifest lists a scene once it is built, never before
        bar.update(1)
    bar.close()
    episodes = write_episode_lists(root, names, opts)
    return BuildReport(root, todo, [n for n in names if n not in todo], episodes, time.perf_counter() - t0, states)
