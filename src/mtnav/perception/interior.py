"""Where the room is: a top-down mask of the walkable interior, standing in for the walls nobody reports.

iTHOR metadata has no walls and RoboTHOR has neither walls nor floor, so we take the conservative view: a sight
line is blocked as soon as, seen from above, it leaves the interior (plus ``WALL_MARGIN``, so that a light switch
or a painting a little beyond the last cells is still seen). The interior is

1. the reachable cells dilated by ``DILATION`` (kept within the floor rectangle, or the rooms, when given);
2. united with every object's footprint (furniture stands inside the room; floor, windows, walls excepted);
3. morphologically closed by ``CLOSING``: a strip narrower than 2 × ``CLOSING`` between the dilated cells and a
   footprint is floor the agent could not quite reach, not a wall (so what remains outside is at least that thick).
   With the real grids the cells stop where the simulator stops the agent, often well short of the furniture
   (a side table 0.8 m past the last cell of a corridor by a bed): at 0.1 m the gap read as wall and 27 of the
   first 250 released bedroom val episodes had a goal no state could see; at 0.3 m none has, and the (state,
   class) pairs in view grow by 0.8-2.5 % per room type on the real grids, 0.3 % on the reconstructed ones;
4. with enclosed pockets filled: a wall is outside space connected to the outside, not unreachable floor behind
   a bed.

Limits: an interior wall thinner than the gap between the reachable rows on its two sides (0.5 m on the 0.25 m
grid) is not found, so the mask alone lets sight pass through thin walls between rooms; procedural apartments,
and RoboTHOR apartments built with known-free cells (``world.robothor_walls``), have ``Wall`` objects, which
occlude as boxes. In single-room iTHOR scenes the mask only clips what
lies beyond the room's edge and behind its re-entrant corners.

Seen from one camera position the interior is summarised by its *isovist*: the free horizontal distance in each
of ``N_AZIMUTH`` directions, found by sphere tracing on the mask's distance field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mtnav.world.scene import Scene

RESOLUTION = 0.05  # metres per mask pixel
DILATION = 0.25  # metres around a reachable cell centre that count as interior (agent radius 0.2 + slack)
CLOSING = 0.3  # metres: non-interior strips thinner than twice this are gaps, not walls
WALL_MARGIN = 0.15  # metres a sight line may run outside the interior (to reach wall-mounted objects)
N_AZIMUTH = 360  # isovist directions, 1° apart; azimuth 0 = +z, 90 = +x (the rotation convention)
STRUCTURAL_TYPES: frozenset[str] = frozenset({"Floor", "Window", "Wall"})  # their boxes are not room interior


@dataclass(frozen=True)
class Interior:
    """A top-down interior mask: pixel (i, j) covers x in origin_x + i*res .. +res, z likewise."""

    origin: tuple[float, float]
    mask: np.ndarray  # (nx, nz) bool
    clearance: np.ndarray  # (nx, nz) float: metres from the pixel centre to the nearest non-interior pixel centre

    def pixel(self, xz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xz = np.asarray(xz, dtype=np.float64)
        i = np.floor((xz[..., 0] - self.origin[0]) / RESOLUTION).astype(np.int64)
        j = np.floor((xz[..., 1] - self.origin[1]) / RESOLUTION).astype(np.int64)
        return i, j

    def inside(self, xz: np.ndarray) -> np.ndarray:
        """Whether top-down points (..., 2) are interior (anything off the mask is not)."""
        i, j = self.pixel(xz)
        nx, nz = self.mask.shape
        ok = (i >= 0) & (i < nx) & (j >= 0) & (j < nz)
        out = np.zeros(i.shape, dtype=bool)
        out[ok] = self.mask[i[ok], j[ok]]
        return out

    def isovist(self, origins: np.ndarray) -> np.ndarray:
        """(C, N_AZIMUTH) float32: free horizontal distance from each origin (C, 2) in each direction."""
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
        az = np.radians(np.arange(N_AZIMUTH) * (360.0 / N_AZIMUTH))
        dirs = np.stack([np.sin(az), np.cos(az)], axis=-1)
        t = np.zeros((len(origins), N_AZIMUTH))
        active = np.ones(t.shape, dtype=bool)
        nx, nz = self.mask.shape
        for _ in range(4 * max(nx, nz)):  # a bound; sphere tracing ends in a few dozen steps
            ci, ai = np.nonzero(active)
            if len(ci) == 0:
                break
            q = origins[ci] + t[ci, ai, None] * dirs[ai]
            i, j = self.pixel(q)
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < nz)
            inside = np.zeros(len(ci), dtype=bool)
            inside[ok] = self.mask[i[ok], j[ok]]
            active[ci[~inside], ai[~inside]] = False
            ci, ai = ci[inside], ai[inside]
            # Non-interior regions are at least 2 * CLOSING thick, so a step of one pixel never jumps one.
            step = np.maximum(self.clearance[i[inside], j[inside]] - RESOLUTION, RESOLUTION)
            t[ci, ai] += step
        return t.astype(np.float32)


def azimuth_bin(dx: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Isovist bin of horizontal directions (dx, dz)."""
    az = np.degrees(np.arctan2(dx, dz)) % 360.0
    return np.round(az / (360.0 / N_AZIMUTH)).astype(np.int64) % N_AZIMUTH


def _rect_pixels(mask_shape: tuple[int, int], origin: tuple[float, float], x0: float, z0: float,
                 x1: float, z1: float) -> tuple[slice, slice]:
    """Pixel slices of every pixel a rectangle touches (at least one, however thin the rectangle)."""
    i0 = int(np.floor((x0 - origin[0]) / RESOLUTION))
    i1 = int(np.floor((x1 - origin[0]) / RESOLUTION)) + 1
    j0 = int(np.floor((z0 - origin[1]) / RESOLUTION))
    j1 = int(np.floor((z1 - origin[1]) / RESOLUTION)) + 1
    nx, nz = mask_shape
    return slice(max(i0, 0), min(max(i1, i0 + 1), nx)), slice(max(j0, 0), min(max(j1, j0 + 1), nz))


def build_interior(scene: Scene, cells: np.ndarray) -> Interior:
    """The interior mask of a scene given its reachable cells (x, z)."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    if len(cells) == 0:
        raise ValueError(f"scene {scene.name!r}: no reachable cells, so no interior to see in")
    feet = [(o.lo[0], o.lo[2], o.hi[0], o.hi[2]) for o in scene.objects if o.object_type not in STRUCTURAL_TYPES]
    pts = np.concatenate([cells - DILATION, cells + DILATION] + [np.array([[f[0], f[1]], [f[2], f[3]]]) for f in feet])
    pad = 2 * CLOSING + 4 * RESOLUTION
    origin = (float(pts[:, 0].min() - pad), float(pts[:, 1].min() - pad))
    shape = (int(np.ceil((pts[:, 0].max() + pad - origin[0]) / RESOLUTION)),
             int(np.ceil((pts[:, 1].max() + pad - origin[1]) / RESOLUTION)))
    seeds = np.ones(shape, dtype=bool)  # False at cell-centre pixels
    ci = np.floor((cells[:, 0] - origin[0]) / RESOLUTION).astype(int)
    cj = np.floor((cells[:, 1] - origin[1]) / RESOLUTION).astype(int)
    seeds[ci, cj] = False
    near_cells = ndimage.distance_transform_edt(seeds) * RESOLUTION <= DILATION
    # Keep the dilation inside the floor / rooms when given (their edges are walls).
    rects = list(scene.rooms) or ([tuple(scene.floor)] if scene.floor else [])
    if rects:
        allowed = np.zeros(shape, dtype=bool)
        for x0, z0, x1, z1 in rects:
            allowed[_rect_pixels(shape, origin, x0, z0, x1, z1)] = True
        allowed[ci, cj] = True  # a reachable cell is interior whatever the floor says
        near_cells &= allowed
    mask = near_cells
    for x0, z0, x1, z1 in feet:
        mask[_rect_pixels(shape, origin, x0, z0, x1, z1)] = True
    # Close gaps narrower than 2 * CLOSING (between the dilated cells and a footprint: not walls), then fill
    # enclosed pockets (unreachable floor behind furniture): a wall is outside space connected to the outside.
    mask = ndimage.distance_transform_edt(~mask) * RESOLUTION <= CLOSING
    mask = ndimage.distance_transform_edt(mask) * RESOLUTION > CLOSING
    mask = ndimage.binary_fill_holes(mask)
    mask[0, :] = mask[-1, :] = mask[:, 0] = mask[:, -1] = False  # a closed border for the sphere tracer
    clearance = ndimage.distance_transform_edt(mask) * RESOLUTION
    return Interior(origin=origin, mask=mask, clearance=clearance)
