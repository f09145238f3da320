"""``mtnav data show``: a top-down PNG of a dataset's scene, optionally with one state's view and what it sees.

The title says where the scene's reachable cells came from and, where a second grid of the scene exists, how the
two differ (cells only in one of them are marked): a real grid is drawn against the reconstruction from the
same objects; a reconstructed iTHOR grid against the real one when the alfworld wheel is in the cache (nothing is
downloaded); a RoboTHOR grid with rebuilt walls against the reconstruction without them.

Works on downloaded data too: without ``scene.json`` the map is drawn from grid.json and the positions encoded in
the objectIds (``Type|x|y|z``), with small boxes since the true extents are unknown there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mtnav.constants import NO_OBJECT_LABEL, TARGET_CLASSES
from mtnav.offline.errors import DatasetError
from mtnav.offline.keys import parse_key
from mtnav.offline.reader import OfflineDataset
from mtnav.offline.scene_data import SceneData
from mtnav.viz.topdown import GridComparison, save_scene_png
from mtnav.world.scene import Scene, SceneObject

_UNKNOWN_BOX = 0.2  # metres: the box drawn for an object whose extent is unknown


def scene_from_ids(data: SceneData) -> Scene:
    """A Scene for maps when only the field's files exist: cells from the states, objects from their ids."""
    cells = np.unique(np.round(data.poses[:, :2].astype(np.float64), 2), axis=0)
    objects = []
    for oid in data.object_ids:
        parts = oid.split("|")
        try:
            x, y, z = (float(v) for v in parts[1:4])
        except (ValueError, IndexError):
            continue
        objects.append(SceneObject(oid, parts[0], (x, y, z), (_UNKNOWN_BOX,) * 3))
    pts = np.concatenate([cells, np.array([[o.center[0], o.center[2]] for o in objects]).reshape(-1, 2)])
    lo, hi = pts.min(axis=0) - 0.3, pts.max(axis=0) + 0.3
    return Scene(name=data.name, room_type=data.room_type or "unknown", floor=(lo[0], lo[1], hi[0], hi[1]),
                 objects=objects, reachable=cells, reachable_source="grid.json", source="downloaded")


def _without_walls(scene: Scene) -> Scene:
    from mtnav.world.walls import WALL_TYPE

    return Scene(name=scene.name, room_type=scene.room_type, floor=scene.floor, rooms=list(scene.rooms),
                 objects=[o for o in scene.objects if o.object_type != WALL_TYPE], agent_y=scene.agent_y,
                 source=scene.source)


def _cached_real(scene: Scene) -> np.ndarray | None:
    """The scene's real grid from the cached alfworld wheel, fitted to its objects; None without one."""
    from mtnav.world.alfworld_fetch import fetch_wheel
    from mtnav.world.alfworld_grids import RealGridError, read_real_grids
    from mtnav.world.grid_drift import fit_real_grid

    fetched = fetch_wheel(download=False)
    if fetched.path is None:
        return None
    try:
        real = read_real_grids(fetched.path)
    except (RealGridError, OSError):
        return None
    if scene.name not in real.cells:
        return None
    return fit_real_grid(_without_walls(scene), real.cells[scene.name])[0]


def grid_comparison(scene: Scene) -> GridComparison | None:
    """The other grid of a real scene to draw against its own (see the module docstring), or None."""
    from mtnav.constants import ITHOR_SCENES
    from mtnav.world.grid_sources import WALLS_PREFIX, grid_kind
    from mtnav.world.reachability import reconstruct_reachable

    if scene.source != "thor" or scene.reachable is None:
        return None
    kind = grid_kind(scene.reachable_source)
    if kind in ("real", "file"):
        return GridComparison(reconstruct_reachable(_without_walls(scene)), "reconstructed")
    if scene.reachable_source.startswith(WALLS_PREFIX):
        return GridComparison(reconstruct_reachable(_without_walls(scene)), "reconstructed without walls")
    if kind == "reconstructed" and scene.name in ITHOR_SCENES:
        real = _cached_real(scene)
        return None if real is None else GridComparison(real, "real (cached alfworld wheel)")
    return None


def show_scene(root: str | Path, scene: str, state: str | None = None, out: str | Path | None = None,
               compare: bool = True) -> Path:
    """Draw ``scene`` of the dataset at ``root``; with ``state``, its view cone, visible objects (red outline)
    and, in the title, the detections of that state."""
    ds = OfflineDataset(root)
    data = ds.open_scene(scene, with_features=state is not None)
    desc = data.scene_description() or scene_from_ids(data)
    pose, highlight, title = None, [], None
    if state is not None:
        s = data.state(state)
        x, z, rot, hor = parse_key(data.keys[s])
        pose = (x, z, rot, hor)
        if data.object_visible is not None:
            highlight = [data.object_ids[i] for i in np.flatnonzero(data.object_visible[s])]
        rows = data.detr(s)
        seen = sorted({TARGET_CLASSES[int(r[257]) - 1] for r in rows if 1 <= int(r[257]) < NO_OBJECT_LABEL})
        title = (f"{scene} state {data.keys[s]}: visible (≤1.5 m) {len(highlight)} object(s); "
                 f"detected {', '.join(seen) or 'nothing'}")
    if out is None:
        suffix = "" if state is None else "_" + state.replace("|", "_")
        out = Path(f"{scene}{suffix}.png")
    try:
        other = grid_comparison(desc) if compare else None
        return save_scene_png(out, desc, pose=pose, highlight=highlight, title=title, compare=other)
    except OSError as e:
        raise DatasetError(out, "", f"cannot write the picture ({e.strerror or e})") from None
