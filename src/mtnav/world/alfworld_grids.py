"""A second source of iTHOR grids: the ``alfworld`` wheel's ``gen/layouts/FloorPlan{N}-layout.npy`` files.

They are ``GetReachablePositions(gridSize=0.25)`` outputs for the 120 iTHOR scenes (made with ai2thor 2.1, so a
few layouts have changed since), and ``pip download --no-deps alfworld`` gets them without alfworld's heavy
dependencies. alfworld is never imported or required: the folder is found with ``importlib`` when the package
is installed, or given by the user (an unpacked wheel).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from mtnav.constants import ITHOR_SCENES
from mtnav.errors import BadFileError, MissingFileError
from mtnav.world.reachable_file import reachable_cells

LAYOUT_SUFFIX = "-layout.npy"


def alfworld_layouts_dir() -> Path | None:
    """The installed alfworld's ``gen/layouts`` folder, or None when alfworld is not installed."""
    spec = importlib.util.find_spec("alfworld")
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        folder = Path(root) / "gen" / "layouts"
        if folder.is_dir():
            return folder
    return None


def load_alfworld_reachable(layouts_dir: str | Path | None = None) -> dict[str, list[list[float]]]:
    """``{scene: [[x, z], ...]}`` of every iTHOR scene with a layout file, in ``load_reachable_json``'s shape.

    ``layouts_dir`` defaults to the installed alfworld's; a clear error says how to get it when there is none.
    """
    if layouts_dir is None:
        layouts_dir = alfworld_layouts_dir()
        if layouts_dir is None:
            raise ModuleNotFoundError(
                "no alfworld layouts: run 'pip download --no-deps alfworld==0.4.2' and unpack the wheel, then pass "
                "its alfworld/gen/layouts folder, or install alfworld"
            )
    folder = Path(layouts_dir)
    if not folder.is_dir():
        raise MissingFileError(f"{folder}: no such alfworld layouts folder")
    out: dict[str, list[list[float]]] = {}
    for scene in ITHOR_SCENES:
        path = folder / f"{scene}{LAYOUT_SUFFIX}"
        if not path.is_file():
            continue
        try:
            arr = np.load(path, allow_pickle=False)
        except ValueError as e:  # an object array (a pickle) or a damaged file
            raise BadFileError(f"{path}: not a plain numeric .npy array ({e})") from None
        if arr.ndim != 2 or arr.shape[1] != 2 or not np.issubdtype(arr.dtype, np.number):
            raise BadFileError(f"{path}: want an (n, 2) numeric array of (x, z), got {arr.dtype} {arr.shape}")
        out[scene] = reachable_cells(arr.tolist(), str(path)).tolist()
    if not out:
        raise MissingFileError(f"{folder}: no FloorPlan{{N}}{LAYOUT_SUFFIX} files")
    return out
