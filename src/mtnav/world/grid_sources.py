"""Where each real scene's reachable cells come from, decided once per build and recorded per scene.

Order of precedence for a ``thor`` scene:

1. ``--reachable FILE``: the user's grid (``file:<name>``), exactly as given;
2. iTHOR: the real grid of the alfworld wheel, fitted to the 5.0 objects (``real:alfworld-0.4.2``, see
   ``grid_drift``), unless ``mode`` is ``reconstructed``;
3. otherwise the reconstruction from geometry (``reconstructed``); for RoboTHOR with ``--free-cells``, with the
   interior walls rebuilt from the free cells of the apartment's variants (``reconstructed+walls:<name>``), the
   variant's own known cells included.

In ``auto`` mode a scene the real grids cannot serve (no wheel, no network, a damaged or missing layout) falls back
to step 3 and its record says why; in ``real`` mode that is an error. Nothing is mixed within a scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mtnav.errors import DataError, OptionError
from mtnav.constants import ITHOR_SCENES, ROBOTHOR_TRAIN, ROBOTHOR_VAL
from mtnav.world.alfworld_grids import RealGridError, RealGrids, read_real_grids
from mtnav.world.grid_drift import DEFAULT_DRIFT, DriftRules, fit_real_grid
from mtnav.world.reachable_file import load_reachable_json, reachable_cells
from mtnav.world.robothor_walls import (
    WALLS_SOURCE_PREFIX as WALLS_PREFIX, rebuild_apartment_walls, robothor_scene_with_walls, with_walls,
)
from mtnav.world.scene import Scene
from mtnav.world.thor import load_thor_scene
from mtnav.world.walls import DEFAULT_WALL_RULES, WallRules

GRID_MODES = ("auto", "real", "reconstructed")
REAL_PREFIX = "real:"
FILE_PREFIX = "file:"
RECONSTRUCTED = "reconstructed"
ROBOTHOR_SET = frozenset(ROBOTHOR_TRAIN + ROBOTHOR_VAL)


def grid_kind(source: str) -> str:
    """``real``, ``file``, ``reconstructed`` or ``other`` (generated, simulator, grid.json) of a grid source."""
    if source.startswith(REAL_PREFIX):
        return "real"
    if source.startswith(FILE_PREFIX):
        return "file"
    if source == RECONSTRUCTED or source.startswith(WALLS_PREFIX):
        return "reconstructed"
    return "other"


def apartment_of(scene: str) -> str:
    """``FloorPlan_Train3_2`` -> ``FloorPlan_Train3``: the five variants of an apartment share their walls."""
    return scene.rsplit("_", 1)[0]


@dataclass
class GridPlan:
    """The resolved grid inputs of a build (small enough to hand to worker processes)."""

    mode: str = "auto"
    reachable: dict[str, list] | None = None
    reachable_name: str | None = None
    real: RealGrids | None = None
    real_note: str = ""  # how the real grids were obtained, or why not
    free_cells: dict[str, list] | None = None
    free_name: str | None = None
    drift: DriftRules = DEFAULT_DRIFT
    walls: WallRules = DEFAULT_WALL_RULES
    _walls_cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.mode not in GRID_MODES:
            raise OptionError(f"--grids: unknown mode {self.mode!r}; choose one of {', '.join(GRID_MODES)}")

    def policy(self) -> dict:
        """What decides the grids, as the manifest records it: a rebuild into the same folder must agree."""
        return {
            "reachable": self.reachable_name,
            "real": None if self.real is None else {"origin": self.real.origin, "sha256": self.real.sha256},
            "free_cells": self.free_name,
        }

    def real_problem(self, name: str) -> str | None:
        """Why the real grids cannot serve iTHOR scene ``name`` (None when they can)."""
        if self.real is None:
            return self.real_note or "no real grids"
        if name in self.real.cells:
            return None
        return self.real.problems.get(name, f"not in {self.real.origin}")


def ithor_fallbacks(plan: GridPlan, names: list[str]) -> dict[str, str]:
    """iTHOR scenes of ``names`` that will not get real cells, with the reason (empty in ``reconstructed`` mode,
    and for scenes a ``--reachable`` file covers)."""
    if plan.mode == "reconstructed":
        return {}
    out = {}
    for n in names:
        if n in ITHOR_SCENES and not (plan.reachable and n in plan.reachable):
            why = plan.real_problem(n)
            if why is not None:
                out[n] = why
    return out


def _known(plan: GridPlan, name: str) -> np.ndarray | None:
    if plan.free_cells is None or name not in plan.free_cells:
        return None
    return reachable_cells(plan.free_cells[name], f"{plan.free_name}: scene {name!r}")


def apartment_walls(plan: GridPlan, name: str) -> list:
    """The wall runs of the apartment of RoboTHOR scene ``name`` from the known-free cells of its variants
    (cached per apartment); empty without ``--free-cells`` or when no variant has cells there."""
    apt = apartment_of(name)
    if apt not in plan._walls_cache:
        variants = {v: c for v in sorted(ROBOTHOR_SET) if apartment_of(v) == apt
                    and (c := _known(plan, v)) is not None}
        plan._walls_cache[apt] = rebuild_apartment_walls(variants, plan.walls) if variants else []
    return plan._walls_cache[apt]


def scene_with_grid(name: str, plan: GridPlan) -> tuple[Scene, dict]:
    """The real scene ``name`` with its cells, and the record of where they came from (for the manifest)."""
    if plan.reachable is not None and name in plan.reachable:
        scene = load_thor_scene(name, reachable=plan.reachable, reachable_name=plan.reachable_name or "reachable")
        record = {"source": scene.reachable_source, "cells": len(scene.reachable)}
        if name in ROBOTHOR_SET and plan.free_cells is not None:  # walls still help visibility
            runs = apartment_walls(plan, name)
            scene = with_walls(scene, runs)
            record["walls"] = len(runs)
        return scene, record
    if name in ITHOR_SCENES and plan.mode != "reconstructed":
        why = plan.real_problem(name)
        if why is None:
            scene = load_thor_scene(name, rebuild=False)
            cells, report = fit_real_grid(scene, plan.real.cells[name], plan.drift)
            scene.reachable, scene.reachable_source = cells, REAL_PREFIX + plan.real.label
            return scene, {"source": scene.reachable_source, **report.to_json()}
        if plan.mode == "real":
            raise DataError(f"scene {name}: no real grid ({why}); use --grids auto to fall back to the "
                             "reconstruction, or give the grid with --reachable")
        scene = load_thor_scene(name)
        return scene, {"source": scene.reachable_source, "cells": len(scene.reachable), "fallback": why}
    if name in ROBOTHOR_SET and plan.free_cells is not None:
        known = {v: c for v in sorted(ROBOTHOR_SET) if apartment_of(v) == apartment_of(name)
                 and (c := _known(plan, v)) is not None}
        if known:
            runs = apartment_walls(plan, name)
            scene = robothor_scene_with_walls(name, runs, known, plan.free_name or "free-cells")
            return scene, {"source": scene.reachable_source, "cells": len(scene.reachable), "walls": len(runs),
                           "known_cells": int(len(known.get(name, ())))}
    scene = load_thor_scene(name)
    record = {"source": scene.reachable_source, "cells": len(scene.reachable)}
    if name in ROBOTHOR_SET:
        record["note"] = "no interior walls (no --free-cells for this apartment): paths may cross walls"
    return scene, record


def read_grid_plan(mode: str = "auto", reachable: Path | None = None, alfworld: Path | None = None,
                   free_cells: Path | None = None, download: bool = True, need_real: bool = True) -> GridPlan:
    """Resolve the inputs once: read the files, and get the real grids (a given wheel or folder, else the cache,
    else a download) when ``mode`` is not ``reconstructed`` and ``need_real`` (iTHOR scenes are to be built).

    A wheel the user names that cannot be read is an error in every mode; the cached or downloaded one falling
    short is an error in ``real`` mode and a recorded fallback in ``auto`` mode.
    """
    plan = GridPlan(mode=mode)
    if reachable is not None:
        plan.reachable, plan.reachable_name = load_reachable_json(reachable), Path(reachable).name
    if free_cells is not None:
        plan.free_cells, plan.free_name = load_reachable_json(free_cells), Path(free_cells).name
    if mode == "reconstructed" or not need_real:
        if alfworld is not None and mode == "reconstructed":
            raise OptionError("--alfworld: given with --grids reconstructed, which uses no real grids")
        return plan
    if alfworld is not None:
        plan.real, plan.real_note = read_real_grids(alfworld), f"given {alfworld}"
        return plan
    from mtnav.world.alfworld_fetch import fetch_wheel

    fetched = fetch_wheel(download)
    plan.real_note = fetched.note
    if fetched.path is not None:
        try:
            plan.real = read_real_grids(fetched.path)
        except RealGridError as e:
            plan.real_note = str(e)
    if plan.real is None and mode == "real":
        raise DataError(f"--grids real: no real grids ({plan.real_note}); give the wheel with --alfworld "
                           "(pip download --no-deps alfworld==0.4.2) or use --grids auto")
    return plan


__all__ = ["GRID_MODES", "REAL_PREFIX", "FILE_PREFIX", "RECONSTRUCTED", "WALLS_PREFIX", "grid_kind", "apartment_of",
           "GridPlan", "ithor_fallbacks", "apartment_walls", "scene_with_grid", "read_grid_plan"]
