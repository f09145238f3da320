"""The real iTHOR grids that the ``alfworld`` wheel ships: ``alfworld/gen/layouts/FloorPlan{N}-layout.npy``.

Each file is an (n, 2) float64 array of the (x, z) cells of ``GetReachablePositions(gridSize=0.25)`` in ai2thor
2.1, *kept only where the agent could also turn in place and tilt its head* (alfworld's
``precompute_layout_locations.py`` drops the other points), so it lacks a one-cell fringe along walls and furniture
(``grid_drift`` restores it). The wheel is read as a zip; alfworld is never imported or installed. A folder works
too (an unpacked wheel, or the ``layouts`` folder itself).

Bad input is named, never mixed in silently: a file that is not a zip, a wheel that is not alfworld's or holds no
layouts is a ``RealGridError``; a layout whose bytes differ from the wheel's ``RECORD``, that is not a plain
numeric (n, 2) array, or that is missing, is a per-scene problem (``RealGrids.problems``) the caller decides on.
"""

from __future__ import annotations

import base64
import hashlib
import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mtnav.errors import BadFileError, MissingFileError
from mtnav.constants import ITHOR_SCENES
from mtnav.world.reachable_file import reachable_cells

LAYOUTS_DIR = "alfworld/gen/layouts"
LAYOUT_SUFFIX = "-layout.npy"
MAX_LAYOUT_BYTES = 4 * 2**20  # the largest real layout is 8 KB; anything near this is not one


class RealGridError(BadFileError):
    """The given wheel or folder cannot be a source of real grids at all."""


@dataclass
class RealGrids:
    """Real cells of the iTHOR scenes one wheel or folder holds, and why the others could not be read."""

    origin: str  # the wheel's file name or the folder's name, as datasets record it
    cells: dict[str, np.ndarray] = field(default_factory=dict)  # scene -> (n, 2) lattice positions
    problems: dict[str, str] = field(default_factory=dict)  # scene -> why there are no cells for it
    sha256: str | None = None  # of the wheel file (None for a folder)
    version: str | None = None  # alfworld's version, from the wheel's dist-info

    @property
    def label(self) -> str:
        """A short name for grid sources: ``alfworld-0.4.2`` (or the folder's name)."""
        return f"alfworld-{self.version}" if self.version else self.origin

    def add(self, scene: str, data: bytes, where: str) -> None:
        """Read one layout's bytes into ``cells``; a bad one becomes the scene's ``problems`` entry instead."""
        try:
            self.cells[scene] = read_layout(data, where)
        except ValueError as e:
            self.problems[scene] = str(e)

    def describe(self) -> dict:
        return {"origin": self.origin, "sha256": self.sha256, "version": self.version, "scenes": len(self.cells),
                "problems": dict(sorted(self.problems.items()))}


def layout_name(scene: str) -> str:
    return f"{scene}{LAYOUT_SUFFIX}"


def read_layout(data: bytes, where: str) -> np.ndarray:
    """The (n, 2) lattice cells of one ``.npy`` layout's bytes; anything but a plain numeric (n, 2) array of cells
    on the 0.25 m grid is a ``ValueError`` naming ``where``."""
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:  # a pickle (object array), a truncated or foreign file
        raise BadFileError(f"{where}: not a plain numeric .npy array ({e})") from None
    if not isinstance(arr, np.ndarray) or arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0 \
            or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise BadFileError(f"{where}: want an (n, 2) numeric array of (x, z), n >= 1; got {arr.dtype} {arr.shape}")
    return reachable_cells(arr.astype(np.float64).tolist(), where)


def _record_hashes(zf: zipfile.ZipFile, dist_info: str, where: str) -> dict[str, str]:
    """``{path: urlsafe-b64 sha256}`` from the wheel's RECORD (which every wheel must have)."""
    try:
        text = zf.read(f"{dist_info}/RECORD").decode("utf-8")
    except KeyError:
        raise RealGridError(f"{where}: damaged wheel, no {dist_info}/RECORD") from None
    out = {}
    for line in text.splitlines():
        parts = line.rsplit(",", 2)
        if len(parts) == 3 and parts[1].startswith("sha256="):
            out[parts[0]] = parts[1][len("sha256="):]
    return out


def _digest(data: bytes) -> str:
    return base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def read_wheel(path: str | Path) -> RealGrids:
    """The layouts of an alfworld wheel (a zip), each checked against the wheel's RECORD."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MissingFileError(f"{path}: no such alfworld wheel") from None
    try:
        zf = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile:
        raise RealGridError(f"{path}: not a wheel (not a zip file; damaged or truncated?)") from None
    with zf:
        names = zf.namelist()
        dist = sorted({n.split("/", 1)[0] for n in names if n.split("/", 1)[0].endswith(".dist-info")})
        ours = [d for d in dist if d.split("-", 1)[0].lower() == "alfworld"]
        if not ours:
            raise RealGridError(f"{path}: not an alfworld wheel (its dist-info: {', '.join(dist) or 'none'})")
        version = ours[0][len("alfworld-"):-len(".dist-info")] or None
        record = _record_hashes(zf, ours[0], str(path))
        layouts = {n for n in names if n.startswith(LAYOUTS_DIR + "/") and n.endswith(LAYOUT_SUFFIX)}
        if not layouts:
            raise RealGridError(f"{path}: an alfworld wheel without {LAYOUTS_DIR}/FloorPlan{{N}}{LAYOUT_SUFFIX} files")
        grids = RealGrids(origin=path.name, sha256=hashlib.sha256(raw).hexdigest(), version=version)
        for scene in ITHOR_SCENES:
            member = f"{LAYOUTS_DIR}/{layout_name(scene)}"
            where = f"{path.name}: {member}"
            if member not in layouts:
                grids.problems[scene] = f"not in {path.name}"
                continue
            info = zf.getinfo(member)
            if info.file_size > MAX_LAYOUT_BYTES:
                grids.problems[scene] = f"{where}: {info.file_size} bytes, too large for a layout"
                continue
            try:
                data = zf.read(member)
            except (zipfile.BadZipFile, OSError, EOFError) as e:  # a bad CRC, a truncated member
                grids.problems[scene] = f"{where}: damaged ({e})"
                continue
            if record.get(member) != _digest(data):
                grids.problems[scene] = f"{where}: damaged (its sha256 is not the one in RECORD)"
                continue
            grids.add(scene, data, where)
    return grids


def read_folder(path: str | Path) -> RealGrids:
    """The layouts of an unpacked wheel: ``path`` holds ``alfworld/gen/layouts/`` or is that folder."""
    path = Path(path)
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such alfworld layouts folder")
    folder = path / LAYOUTS_DIR if (path / LAYOUTS_DIR).is_dir() else path
    if not any(folder.glob(f"FloorPlan*{LAYOUT_SUFFIX}")):
        raise RealGridError(f"{path}: no {LAYOUTS_DIR}/FloorPlan{{N}}{LAYOUT_SUFFIX} files in this folder")
    grids = RealGrids(origin=path.name)
    for scene in ITHOR_SCENES:
        file = folder / layout_name(scene)
        if not file.is_file():
            grids.problems[scene] = f"not in {path}"
            continue
        grids.add(scene, file.read_bytes(), str(file))
    return grids


def read_real_grids(path: str | Path) -> RealGrids:
    """A wheel file or a folder, whichever ``path`` is."""
    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"{path}: no such alfworld wheel or layouts folder")
    return read_folder(path) if path.is_dir() else read_wheel(path)


def load_alfworld_reachable(layouts: str | Path) -> dict[str, list[list[float]]]:
    """``{scene: [[x, z], ...]}`` of every readable layout (``load_reachable_json``'s shape); any damaged or
    malformed layout is an error here (a strict reader for tools and tests)."""
    grids = read_real_grids(layouts)
    bad = {s: p for s, p in grids.problems.items() if not p.startswith("not in ")}
    if bad:
        raise BadFileError(next(iter(bad.values())))
    return {s: c.tolist() for s, c in grids.cells.items()}


__all__ = ["LAYOUTS_DIR", "LAYOUT_SUFFIX", "RealGridError", "RealGrids", "layout_name", "read_layout",
           "read_wheel", "read_folder", "read_real_grids", "load_alfworld_reachable"]
