"""Reachable cells rebuilt from geometry, for scenes whose simulator grid the user does not have.

AI2-THOR's grid is every 0.25 m lattice point (multiples of 0.25 in world x and z, as every cell of the shared
grids is) where the agent's 0.2 m capsule fits, flood-filled from the agent with the four axis moves. We have
only axis-aligned object boxes and, for single-room scenes, no walls, so the rebuild is:

1. **Extent.** When ``scene.rooms`` lists rectangles the walls are known (procedural scenes): lattice points at
   least the agent radius inside ``scene.floor`` and inside some room (interior walls are ``Wall`` objects with
   doorway gaps). When it is empty (iTHOR, RoboTHOR) the ``Floor`` box is only a bound (the floor mesh runs past
   the walls, and under other parts of the house in L-shaped rooms), so it is cut to the bounding box of the
   object layout (furniture stands against the walls; windows, paintings, light switches hang on them), widened
   by ``layout_margin``.
2. **Obstacles.** Floor-standing things: an object blocks when its box starts within ``max_bottom`` of the floor
   and reaches ``min_top`` above it, unless it rests on another receptacle (its parent is not the Floor: it lies
   within that receptacle's footprint), or its type is in ``ignore_types``: the Floor and the wall-mounted types,
   which sit in walls we do not model. A ``CounterTop`` blocks only when free-standing (an island, further than
   ``island_gap`` from every side of the extent): one axis-aligned box spans an L-shaped counter along the walls
   and the open floor it encloses, while the cabinets, drawers and fridge beneath such a counter block anyway.
3. **Clearance.** A point is blocked when it lies closer than the agent radius (0.2 m) to a blocking footprint,
   except that furniture with legs or rounded outlines (``open_types``: chairs, tables, sofas, lamps, toilets)
   gets ``open_clearance``: its box overstates its outline and the measured grids come closer to it.
4. **Connectivity.** The largest 4-connected component (the agent's start is not in the metadata).

The rules were tuned on the 120 iTHOR scenes against the shared ``reachable/ithor.json`` (a lower bound of the
true grids: the union of known episode cells, so recall is the number to trust and precision is pessimistic);
``mtnav.world.grid_report.reconstruction_report`` recomputes these cell-pooled figures (default rules, procthor 0.0.1.dev2 layouts):

=============  =========  ======  ====================  ==============================================
room type      precision  recall  median cells (ours)   median cells (lower-bound grid)
=============  =========  ======  ====================  ==============================================
kitchen        0.740      0.952   146                   120
living_room    0.652      0.948   306                   208
bedroom        0.678      0.938   134                   108
bathroom       0.764      0.925   84                    68
all iTHOR      0.691      0.944
RoboTHOR       0.831      0.941   311                   288 (75 apartments of ``reachable/robothor.json``)
=============  =========  ======  ====================  ==============================================

Against the ``alfworld`` layouts (ai2thor 2.1, without the cells where the agent could not turn) recall is
0.94-0.97 and precision 0.60-0.63. Against every cell known to be reachable (the shared grids, the alfworld
layouts and the released val episodes' starts) precision is 0.76-0.84: half the false cells border a true cell
(a one-cell fringe along walls and furniture) and a fifth lie a metre or more from any true cell, in parts of
L-shaped rooms that the Floor box and the layout's bounding box both cover but walls close off. iTHOR builds now
use the alfworld layouts themselves (``grid_sources``, ``grid_drift``); this rebuild is the fallback. RoboTHOR
apartments have interior walls the metadata does not hold: 95 % of the false cells border a true one, i.e. sit on
the wall lines, and the rebuild joins rooms through walls; ``robothor_walls`` rebuilds the walls from known-free
cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtnav.constants import AGENT_RADIUS, GRID_SIZE
from mtnav.world.grid_cells import cell_set, components_4
from mtnav.world.scene import Scene, SceneObject

WALL_MOUNTED_TYPES = frozenset({
    "Window", "Painting", "Poster", "Mirror", "LightSwitch", "Blinds", "Curtains", "ShowerCurtain", "ShowerHead",
    "HandTowelHolder", "TowelHolder", "ToiletPaperHanger",
})
OPEN_TYPES = frozenset({
    "Chair", "ArmChair", "Sofa", "Stool", "DiningTable", "CoffeeTable", "SideTable", "Desk", "FloorLamp", "Toilet",
    "Bathtub", "BathtubBasin", "TVStand", "Ottoman", "Footstool", "DogBed", "LaundryHamper",
})
WALL_TYPE = "Wall"  # procedural apartments' interior walls; AI2-THOR's metadata has none


@dataclass(frozen=True)
class ObstacleRules:
    """The knobs of the rebuild (defaults: the tuned values, see the module docstring)."""

    radius: float = AGENT_RADIUS  # clearance from walls and solid furniture
    open_clearance: float = 0.1  # clearance from furniture of open_types
    min_top: float = 0.05  # a box whose top is lower than this above the floor is stepped over (rugs, mats)
    max_bottom: float = 1.5  # a box whose bottom is higher than this above the floor is passed under
    layout_margin: float = 0.1  # metres the layout's bounding box is widened before cutting the Floor box
    ignore_types: frozenset[str] = frozenset({"Floor"}) | WALL_MOUNTED_TYPES
    open_types: frozenset[str] = OPEN_TYPES
    island_types: frozenset[str] = frozenset({"CounterTop"})  # block only when free-standing
    island_gap: float = 0.35  # metres from a side of the extent within which a counter counts as against a wall


DEFAULT_RULES = ObstacleRules()


def floor_height(scene: Scene) -> float:
    """The floor's y: the top of iTHOR's Floor box; 0 where there is none (RoboTHOR, procedural)."""
    floors = [o for o in scene.objects if o.object_type == "Floor"]
    return float(floors[0].hi[1]) if floors else 0.0


def blocks(obj: SceneObject, floor_y: float, rules: ObstacleRules = DEFAULT_RULES) -> bool:
    """Whether an object stands on the floor in the agent's way, by type and height (islands: see below)."""
    if obj.object_type in rules.ignore_types:
        return False
    if obj.parent is not None and not obj.parent.startswith("Floor|"):
        return False
    return obj.lo[1] - floor_y <= rules.max_bottom and obj.hi[1] - floor_y >= rules.min_top


def free_standing(obj: SceneObject, extent: tuple[float, float, float, float], gap: float) -> bool:
    """Whether a box keeps at least ``gap`` from all four sides of the extent (a kitchen island, not a wall counter)."""
    x0, z0, x1, z1 = extent
    return min(obj.lo[0] - x0, x1 - obj.hi[0], obj.lo[2] - z0, z1 - obj.hi[2]) >= gap


def obstacle_footprints(scene: Scene, rules: ObstacleRules = DEFAULT_RULES) -> tuple[np.ndarray, np.ndarray]:
    """(m, 4) x0, z0, x1, z1 footprints of the blocking objects and (m,) the clearance each needs."""
    fy = floor_height(scene)
    extent = walkable_extent(scene, rules)
    obs = [
        o for o in scene.objects
        if blocks(o, fy, rules)
        and (o.object_type not in rules.island_types or free_standing(o, extent, rules.island_gap))
    ]
    boxes = np.array([(o.lo[0], o.lo[2], o.hi[0], o.hi[2]) for o in obs], dtype=np.float64).reshape(-1, 4)
    clear = np.array([rules.open_clearance if o.object_type in rules.open_types else rules.radius for o in obs])
    return boxes, clear.reshape(-1)


def walkable_extent(scene: Scene, rules: ObstacleRules = DEFAULT_RULES) -> tuple[float, float, float, float]:
    """The rectangle the agent's centre may use before obstacles: the floor, cut to the layout if walls are unknown."""
    x0, z0, x1, z1 = scene.floor
    if not scene.rooms:
        objs = [o for o in scene.objects if o.object_type != "Floor"]
        if objs:
            lo = np.min([o.lo for o in objs], axis=0) - rules.layout_margin
            hi = np.max([o.hi for o in objs], axis=0) + rules.layout_margin
            x0, z0, x1, z1 = max(x0, lo[0]), max(z0, lo[2]), min(x1, hi[0]), min(z1, hi[2])
    return float(x0), float(z0), float(x1), float(z1)


def lattice_points(rect: tuple[float, float, float, float], inset: float) -> np.ndarray:
    """(n, 2) lattice points (multiples of GRID_SIZE) at least ``inset`` inside a rectangle, x-major order."""
    x0, z0, x1, z1 = rect
    eps = 1e-9
    i = np.arange(np.ceil((x0 + inset) / GRID_SIZE - eps), np.floor((x1 - inset) / GRID_SIZE + eps) + 1)
    j = np.arange(np.ceil((z0 + inset) / GRID_SIZE - eps), np.floor((z1 - inset) / GRID_SIZE + eps) + 1)
    ii, jj = np.meshgrid(i, j, indexing="ij")
    return np.stack([ii.ravel(), jj.ravel()], axis=1).astype(np.float64) * GRID_SIZE


def clear_of(points: np.ndarray, boxes: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """(n,) bool: points at least their box's clearance from every footprint (touching exactly is allowed)."""
    if len(boxes) == 0 or len(points) == 0:
        return np.ones(len(points), dtype=bool)
    px, pz = points[:, 0:1], points[:, 1:2]
    dx = np.maximum(np.maximum(boxes[None, :, 0] - px, 0.0), px - boxes[None, :, 2])
    dz = np.maximum(np.maximum(boxes[None, :, 1] - pz, 0.0), pz - boxes[None, :, 3])
    return ~((dx * dx + dz * dz) < clearance[None, :] ** 2 - 1e-9).any(axis=1)


def in_rooms(points: np.ndarray, rooms: list[tuple[float, float, float, float]]) -> np.ndarray:
    """(n,) bool: points inside (or on the edge of) at least one room rectangle."""
    inside = np.zeros(len(points), dtype=bool)
    for x0, z0, x1, z1 in rooms:
        inside |= ((points[:, 0] >= x0 - 1e-9) & (points[:, 0] <= x1 + 1e-9)
                   & (points[:, 1] >= z0 - 1e-9) & (points[:, 1] <= z1 + 1e-9))
    return inside


def free_cells(scene: Scene, rules: ObstacleRules = DEFAULT_RULES) -> np.ndarray:
    """Every lattice point the agent fits at, before connectivity."""
    pts = lattice_points(walkable_extent(scene, rules), rules.radius)
    if scene.rooms:
        pts = pts[in_rooms(pts, scene.rooms)]
    boxes, clear = obstacle_footprints(scene, rules)
    return pts[clear_of(pts, boxes, clear)]


def reconstruct_reachable(scene: Scene, rules: ObstacleRules = DEFAULT_RULES) -> np.ndarray:
    """(n, 2) reachable cells rebuilt from the scene's geometry: the largest 4-connected set of free points."""
    comps = components_4(free_cells(scene, rules))
    return comps[0] if comps else np.zeros((0, 2), dtype=np.float64)


def compare_cells(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Precision and recall of predicted cells against true cells (as lattice cells), with both counts."""
    p, t = cell_set(pred), cell_set(truth)
    hit = len(p & t)
    return {
        "precision": hit / len(p) if p else 0.0, "recall": hit / len(t) if t else 0.0,
        "n_pred": len(p), "n_truth": len(t),
    }
