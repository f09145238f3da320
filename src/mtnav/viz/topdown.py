"""Top-down maps of a scene: reachable cells, object boxes by class, and optionally one state's view.

The same drawing serves ``mtnav data show`` and, later, trajectory figures; it reads only the ``Scene``
description, so it works for every source.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

from mtnav.constants import CLASS_INDEX, FIELD_OF_VIEW, GRID_SIZE, TARGET_CLASSES, VISIBILITY_DISTANCE  # noqa: E402
from mtnav.fileio import atomic_path  # noqa: E402
from mtnav.world.grid_cells import cell_set, from_lattice  # noqa: E402
from mtnav.world.scene import Scene  # noqa: E402
from mtnav.world.walls import WALL_TYPE  # noqa: E402

_CMAP = plt.get_cmap("tab20", 20)


def class_colour(object_type: str) -> tuple[float, float, float, float]:
    """A fixed colour per target class; other objects are grey."""
    if object_type in CLASS_INDEX:
        i = CLASS_INDEX[object_type]
        r, g, b, _ = _CMAP(i % 20)
        if i >= 20:  # the last two targets get darker shades of the first two
            r, g, b = r * 0.6, g * 0.6, b * 0.6
        return (r, g, b, 0.85)
    return (0.55, 0.55, 0.55, 0.35)


@dataclass(frozen=True)
class GridComparison:
    """Another grid of the same scene to draw against its own: cells only in one of them stand out."""

    cells: np.ndarray  # (n, 2) x, z
    label: str  # e.g. "reconstructed", "real:alfworld-0.4.2"


def grid_difference(mine: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(both, only mine, only other) as (k, 2) x, z arrays."""
    a, b = cell_set(mine), cell_set(other)

    def arr(s: set) -> np.ndarray:
        return from_lattice(np.array(sorted(s), dtype=np.int64).reshape(-1, 2))

    return arr(a & b), arr(a - b), arr(b - a)


def comparison_caption(scene: Scene, compare: GridComparison | None) -> str:
    """``grid: real:alfworld-0.4.2, 164 cells; vs reconstructed: 35 only here, 60 only there``."""
    n = 0 if scene.reachable is None else len(scene.reachable)
    text = f"grid: {scene.reachable_source or 'unknown source'}, {n} cells"
    if compare is not None and scene.reachable is not None:
        _, mine, other = grid_difference(scene.reachable, compare.cells)
        text += f"; vs {compare.label}: {len(mine)} only here (green), {len(other)} only there (red x)"
    return text


def _draw_cells(ax: plt.Axes, scene: Scene, compare: GridComparison | None) -> None:
    if scene.reachable is None or not len(scene.reachable):
        return
    if compare is None:
        ax.scatter(scene.reachable[:, 0], scene.reachable[:, 1], s=6, c="#3a7bd5", marker="s", lw=0, zorder=2)
        return
    both, mine, other = grid_difference(scene.reachable, compare.cells)
    ax.scatter(both[:, 0], both[:, 1], s=6, c="#3a7bd5", marker="s", lw=0, zorder=2)
    ax.scatter(mine[:, 0], mine[:, 1], s=10, c="#2ca02c", marker="s", lw=0, zorder=2)
    ax.scatter(other[:, 0], other[:, 1], s=14, c="#d62728", marker="x", lw=0.8, zorder=2)


def draw_scene(
    ax: plt.Axes,
    scene: Scene,
    pose: Sequence[float] | None = None,
    highlight: Iterable[str] = (),
    label_targets: bool = True,
    compare: GridComparison | None = None,
) -> None:
    """Draw ``scene`` on ``ax`` (x to the right, z up). ``pose`` = (x, z, rotation, horizon) adds the view cone;
    ``highlight`` are objectIds drawn with a thick outline (e.g. the objects visible from that pose); ``compare``
    marks the cells only the scene's grid has (green) and only the other grid has (red x)."""
    x0, z0, x1, z1 = scene.floor
    ax.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, facecolor=(0.96, 0.94, 0.9), edgecolor="black", lw=1.2))
    for rx0, rz0, rx1, rz1 in scene.rooms:
        ax.add_patch(Rectangle((rx0, rz0), rx1 - rx0, rz1 - rz0, fill=False, edgecolor="black", lw=0.8))
    _draw_cells(ax, scene, compare)
    highlight = set(highlight)
    seen_types: dict[str, tuple] = {}
    # Big objects first so small ones stay on top.
    for obj in sorted(scene.objects, key=lambda o: -o.size[0] * o.size[2]):
        if obj.object_type == "Floor":
            continue
        colour = (0.1, 0.1, 0.1, 0.9) if obj.object_type == WALL_TYPE else class_colour(obj.object_type)
        lo, hi = obj.lo, obj.hi
        hl = obj.object_id in highlight
        ax.add_patch(Rectangle(
            (lo[0], lo[2]), hi[0] - lo[0], hi[2] - lo[2], facecolor=colour,
            edgecolor="red" if hl else (0.2, 0.2, 0.2, 0.6), lw=2.0 if hl else 0.4, zorder=3 if hl else 1,
        ))
        if obj.object_type in CLASS_INDEX:
            seen_types[obj.object_type] = colour
    if pose is not None:
        _draw_view(ax, pose)
    if label_targets and seen_types:
        handles = [Rectangle((0, 0), 1, 1, facecolor=c) for c in seen_types.values()]
        order = sorted(range(len(handles)), key=lambda i: TARGET_CLASSES.index(list(seen_types)[i]))
        ax.legend([handles[i] for i in order], [list(seen_types)[i] for i in order], loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    pad = GRID_SIZE
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(z0 - pad, z1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")


def _draw_view(ax: plt.Axes, pose: Sequence[float]) -> None:
    """The 90° view cone out to the 1.5 m visibility distance, and an arrow for the heading."""
    x, z, rot = float(pose[0]), float(pose[1]), float(pose[2])
    half = math.radians(FIELD_OF_VIEW / 2)
    heading = math.radians(rot)  # 0 = +z, 90 = +x
    pts = [(x, z)]
    for k in range(17):
        a = heading - half + 2 * half * k / 16
        pts.append((x + VISIBILITY_DISTANCE * math.sin(a), z + VISIBILITY_DISTANCE * math.cos(a)))
    ax.add_patch(Polygon(pts, closed=True, facecolor=(1.0, 0.8, 0.0, 0.25), edgecolor="orange", lw=1, zorder=4))
    ax.annotate("", xy=(x + 0.3 * math.sin(heading), z + 0.3 * math.cos(heading)), xytext=(x, z),
                arrowprops=dict(arrowstyle="->", color="black", lw=1.5), zorder=5)


def save_png(fig: plt.Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG atomically (a reader never sees half a picture), close it, return the path."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path


def save_scene_png(
    path: str | Path,
    scene: Scene,
    pose: Sequence[float] | None = None,
    highlight: Iterable[str] = (),
    title: str | None = None,
    compare: GridComparison | None = None,
) -> Path:
    """Write the top-down map of ``scene`` as a PNG (atomically) and return its path; the title's second line
    says where the grid came from (and, with ``compare``, how it differs from the other grid)."""
    x0, z0, x1, z1 = scene.floor
    w = max(4.0, min(12.0, (x1 - x0) * 1.1 + 2.5))
    h = max(3.5, min(10.0, (z1 - z0) * 1.1 + 0.8))
    fig, ax = plt.subplots(figsize=(w, h), dpi=110)
    try:
        draw_scene(ax, scene, pose=pose, highlight=highlight, compare=compare)
        head = title or f"{scene.name} ({scene.room_type}, {scene.source or 'unknown source'})"
        ax.set_title(f"{head}\n{comparison_caption(scene, compare)}", fontsize=8)
        fig.tight_layout()
    except BaseException:
        plt.close(fig)
        raise
    return save_png(fig, path)
