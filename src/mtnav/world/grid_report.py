"""Measuring our reachable grids against grids known to be real (``mtnav data grids``), per room type.

A reference grid file (``{scene: [[x, z], ...]}``) is usually a *lower bound* of the true grids (the cells of
episodes), so recall against it is the figure to trust. Precision is measured against every cell known to be
reachable (the reference, the alfworld layout, the extra cells given, e.g. the released episodes' starts): a
lower bound of the true precision.

iTHOR kinds: ``reconstructed`` (geometry only), ``alfworld`` (the layout as shipped), ``real`` (the layout fitted
to the 5.0 objects: what builds use). RoboTHOR kinds: ``reconstructed`` (no walls), ``walls`` (interior walls
from the reference's cells over the apartment's variants, each variant's own cells added: what builds with
``--free-cells`` use), ``walls, held out`` (walls from the other four variants only, no cells of the variant
itself: recall there is an honest out-of-sample figure). ``on_wall`` counts cells of ours that no variant knows
and that sit between two known cells along x or z (a one-cell gap in the known floor: a wall line);
``mean_path`` is the mean 4-connected path length (moves) between reference cells of a scene, over 30 sources.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from mtnav.constants import ITHOR_SCENES, ROBOTHOR_ROOM, ROOM_TYPES, room_type_of
from mtnav.world.alfworld_grids import RealGrids
from mtnav.world.grid_cells import cell_set
from mtnav.world.grid_drift import DEFAULT_DRIFT, DriftRules, fit_real_grid
from mtnav.world.grid_sources import ROBOTHOR_SET, apartment_of
from mtnav.world.reachability import DEFAULT_RULES, ObstacleRules, reconstruct_reachable
from mtnav.world.reachable_file import reachable_cells
from mtnav.world.robothor_walls import rebuild_apartment_walls, robothor_scene_with_walls
from mtnav.world.thor import load_thor_scene, thor_scene_names

Cells = set[tuple[int, int]]


def on_wall(cells: Cells, known: Cells) -> int:
    """Cells not known free with known-free cells on both sides along x or along z."""
    return sum(1 for i, j in cells - known
               if ((i - 1, j) in known and (i + 1, j) in known) or ((i, j - 1) in known and (i, j + 1) in known))


def mean_path(cells: Cells, targets: Cells, sources: int = 30, seed: int = 0) -> float:
    """Mean 4-connected path length between cells of ``targets`` that lie in ``cells`` (finite paths only)."""
    index = {c: k for k, c in enumerate(sorted(cells))}
    rows, cols = [], []
    for (i, j), k in index.items():
        for nb in ((i + 1, j), (i, j + 1)):
            if nb in index:
                rows += [k, index[nb]]
                cols += [index[nb], k]
    ks = [index[c] for c in sorted(targets) if c in index]
    if len(ks) < 2:
        return float("nan")
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(index), len(index)))
    src = np.random.default_rng(seed).choice(ks, size=min(sources, len(ks)), replace=False)
    d = shortest_path(graph, indices=src, unweighted=True)[:, ks]
    d = d[np.isfinite(d) & (d > 0)]
    return float(d.mean()) if len(d) else float("nan")


class _Pool:
    """Cell counts pooled over the scenes of each (kind, room type)."""

    def __init__(self) -> None:
        self.acc: dict[tuple[str, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))

    def add(self, kind: str, room: str, ours: Cells, reference: Cells, known: Cells, **extra: float) -> None:
        a = self.acc[(kind, room)]
        a["ours"].append(len(ours))
        a["ref"].append(len(reference))
        a["hit_ref"].append(len(ours & reference))
        a["hit_known"].append(len(ours & known))
        for k, v in extra.items():
            a[k].append(v)

    def report(self) -> dict[str, dict[str, dict]]:
        out: dict[str, dict[str, dict]] = {}
        for (kind, room), a in self.acc.items():
            n_ours, n_ref = sum(a["ours"]), sum(a["ref"])
            row = {"n_scenes": len(a["ours"]), "n_pred": n_ours, "n_truth": n_ref,
                   "precision": sum(a["hit_known"]) / n_ours if n_ours else 0.0,
                   "recall": sum(a["hit_ref"]) / n_ref if n_ref else 0.0,
                   "median_pred": float(np.median(a["ours"])), "median_truth": float(np.median(a["ref"]))}
            for key in ("alfworld", "extra"):
                if a[f"n_{key}"]:
                    row[f"recall_{key}"] = sum(a[f"hit_{key}"]) / max(sum(a[f"n_{key}"]), 1)
            if a["on_wall"]:
                row["on_wall"] = int(sum(a["on_wall"]))
            if a["mean_path"]:
                row["mean_path"] = float(np.nanmean(a["mean_path"]))
            out.setdefault(kind, {})[room] = row
        order = {r: i for i, r in enumerate(ROOM_TYPES + (ROBOTHOR_ROOM,))}
        return {k: dict(sorted(rows.items(), key=lambda kv: order.get(kv[0], 99))) for k, rows in out.items()}


def reconstruction_report(reachable_json: dict[str, list], rules: ObstacleRules = DEFAULT_RULES) -> dict[str, dict]:
    """Per room type: cell-pooled precision and recall of the rebuild against a ``{scene: [[x, z], ...]}`` grid.

    Every scene of the mapping that the thor source knows is rebuilt; the figures pool cells over the scenes of
    a room type (``n_scenes``, ``n_pred``, ``n_truth`` are totals; ``median_pred``/``median_truth`` per scene).
    """

    known = set(thor_scene_names("all"))
    pooled: dict[str, dict[str, list[int]]] = {}
    for name, cells in reachable_json.items():
        if name not in known:
            continue
        truth = cell_set(reachable_cells(cells, f"reachable: scene {name!r}"))
        pred = cell_set(reconstruct_reachable(load_thor_scene(name, rebuild=False), rules))
        acc = pooled.setdefault(room_type_of(name), {"hit": [], "pred": [], "truth": []})
        acc["hit"].append(len(pred & truth))
        acc["pred"].append(len(pred))
        acc["truth"].append(len(truth))
    report = {}
    for room, acc in sorted(pooled.items()):
        hit, n_pred, n_truth = sum(acc["hit"]), sum(acc["pred"]), sum(acc["truth"])
        report[room] = {
            "precision": hit / n_pred if n_pred else 0.0, "recall": hit / n_truth if n_truth else 0.0,
            "n_scenes": len(acc["pred"]), "n_pred": n_pred, "n_truth": n_truth,
            "median_pred": float(np.median(acc["pred"])), "median_truth": float(np.median(acc["truth"])),
        }
    return report


def ithor_report(reference: Mapping[str, list], real: RealGrids | None = None,
                 extra: Mapping[str, Cells] | None = None, drift: DriftRules = DEFAULT_DRIFT) -> dict:
    """``{kind: {room: figures}}`` for the iTHOR scenes of ``reference`` (see the module docstring)."""
    pool = _Pool()
    extra = extra or {}
    for name, cells in reference.items():
        if name not in ITHOR_SCENES:
            continue
        ref = cell_set(reachable_cells(cells, f"reference: scene {name!r}"))
        scene = load_thor_scene(name, rebuild=False)
        alf = cell_set(real.cells[name]) if real is not None and name in real.cells else set()
        more = set(extra.get(name, ()))
        known = ref | alf | more
        kinds = {"reconstructed": cell_set(reconstruct_reachable(scene))}
        if alf:
            kinds["alfworld"] = alf
            kinds["real"] = cell_set(fit_real_grid(scene, real.cells[name], drift)[0])
        for kind, ours in kinds.items():
            figures: dict[str, float] = {"n_extra": len(more), "hit_extra": len(ours & more)}
            if alf:
                figures.update(n_alfworld=len(alf), hit_alfworld=len(ours & alf))
            pool.add(kind, room_type_of(name), ours, ref, known, **figures)
    return pool.report()


def robothor_report(reference: Mapping[str, list],
                    progress: Callable[[str], None] | None = None) -> dict:
    """``{kind: {"apartment": figures}}`` for the RoboTHOR variants of ``reference`` (see the module docstring)."""
    cells = {n: reachable_cells(c, f"reference: scene {n!r}") for n, c in reference.items() if n in ROBOTHOR_SET}
    by_apt: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
    for n, c in cells.items():
        by_apt[apartment_of(n)][n] = c
    pool = _Pool()
    for apt, known in sorted(by_apt.items()):
        if progress:
            progress(apt)
        union = set().union(*(cell_set(c) for c in known.values()))
        runs = rebuild_apartment_walls(known)
        for name, own in known.items():
            ref = cell_set(own)
            kinds = {"reconstructed": cell_set(load_thor_scene(name).reachable),
                     "walls": cell_set(robothor_scene_with_walls(name, runs, known, "reference").reachable)}
            others = {v: c for v, c in known.items() if v != name}
            if others:
                held_runs = rebuild_apartment_walls(others)
                kinds["walls, held out"] = cell_set(
                    robothor_scene_with_walls(name, held_runs, others, "reference").reachable)
            for kind, ours in kinds.items():
                pool.add(kind, "apartment", ours, ref, ref, on_wall=on_wall(ours, union),
                         mean_path=mean_path(ours, ref))
    return pool.report()


__all__ = ["on_wall", "mean_path", "ithor_report", "robothor_report", "reconstruction_report"]
