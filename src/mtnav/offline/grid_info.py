"""Where a dataset's scenes got their reachable cells, for ``mtnav data check`` and ``mtnav data show``.

The manifest's ``grids`` records say it for datasets built here; a scene's ``scene.json`` (``reachable_source``)
says it too, and for downloaded data (no manifest, no scene.json) the cells are simply ``grid.json``'s.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from mtnav.offline.errors import DatasetError
from mtnav.offline.manifest import read_manifest
from mtnav.offline.reader import COMPLETE_MARKER
from mtnav.world.scene import SCENE_FILE

DOWNLOADED = "grid.json"


def scene_json_source(scene_dir: Path) -> str | None:
    """``reachable_source`` of a scene's scene.json, read without parsing the objects (None when absent)."""
    path = scene_dir / SCENE_FILE
    if not path.is_file():
        return None
    try:
        src = json.loads(path.read_text()).get("reachable_source")
    except (OSError, ValueError, AttributeError):
        return None
    return src if isinstance(src, str) and src else None


def grid_sources(root: str | Path, scenes: list[str] | None = None) -> dict[str, dict]:
    """``{scene: record}`` with at least ``"source"``: the manifest's record, else scene.json's source, else the
    ``.complete`` marker's, else ``grid.json`` (a downloaded scene)."""
    root = Path(root)
    try:
        manifest = read_manifest(root)
    except DatasetError:
        manifest = None
    if scenes is None:
        scenes = list(manifest.scenes) if manifest else sorted(
            p.name for p in root.iterdir() if p.is_dir() and (p / "graph.json").exists())
    out: dict[str, dict] = {}
    for name in scenes:
        rec = dict(manifest.grids[name]) if manifest and name in manifest.grids else None
        if rec is None:
            src = scene_json_source(root / name) or _marker_source(root / name)
            rec = {"source": src or DOWNLOADED}
        out[name] = rec
    return out


def _marker_source(scene_dir: Path) -> str | None:
    try:
        info = json.loads((scene_dir / COMPLETE_MARKER).read_text())
    except (OSError, ValueError):
        return None
    src = info.get("reachable") if isinstance(info, dict) else None
    return src if isinstance(src, str) and src else None


def summarize_sources(records: dict[str, dict]) -> str:
    """``grids: 118 real:alfworld-0.4.2, 2 reconstructed (fallback: FloorPlan5: not in ...)``."""
    if not records:
        return "grids: no scenes"
    counts = Counter(r["source"] for r in records.values())
    text = "grids: " + ", ".join(f"{n} {src}" for src, n in counts.most_common())
    fallbacks = {s: str(r["fallback"]) for s, r in records.items() if r.get("fallback")}
    if fallbacks:
        text += f" (fell back to the reconstruction: {group_reasons(fallbacks)})"
    return text


def minority_lines(records: dict[str, dict], limit: int = 10) -> list[str]:
    """For datasets whose scenes have several grid sources: one line per source but the commonest, naming its
    scenes (at most ``limit``)."""
    counts = Counter(r["source"] for r in records.values())
    lines = []
    for src, _ in counts.most_common()[1:]:
        names = [s for s, r in records.items() if r["source"] == src]
        more = f" and {len(names) - limit} more" if len(names) > limit else ""
        lines.append(f"  {src}: {', '.join(names[:limit])}{more}")
    return lines


def group_reasons(reasons: dict[str, str]) -> str:
    """``FloorPlan1, FloorPlan2, FloorPlan3 and 117 more: <why>; FloorPlan9: <why>`` (scenes grouped by reason)."""
    why: dict[str, list[str]] = {}
    for scene, reason in reasons.items():
        why.setdefault(reason, []).append(scene)
    return "; ".join(f"{', '.join(names[:3])}{f' and {len(names) - 3} more' if len(names) > 3 else ''}: {reason}"
                     for reason, names in why.items())


__all__ = ["DOWNLOADED", "scene_json_source", "grid_sources", "summarize_sources", "minority_lines", "group_reasons"]
