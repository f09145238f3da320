"""``manifest.json``: what a dataset built here is (source, seed, noise model, scenes, feature layout), so a
result can say which data it came from. Downloaded datasets have none; the reader then infers from folders."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mtnav.constants import ROBOTHOR_ROOM, ROOM_TYPES
from mtnav.offline.errors import DatasetError
from mtnav.offline.jsonfile import dump_json, load_json

MANIFEST_FILE = "manifest.json"
MANIFEST_VERSION = 1
FEATURE_KINDS = ("compact", "dense")


@dataclass
class Manifest:
    """The dataset's description; ``scenes`` maps scene name → room type, in build order."""

    source: str
    seed: int
    scenes: dict[str, str]
    features: str = "compact"
    noise: dict = field(default_factory=dict)
    build: dict = field(default_factory=dict)
    format_version: int = MANIFEST_VERSION
    # Where each scene's reachable cells came from ({scene: {"source": ..., counts, "fallback": why}}) and what
    # decided it (the build's grid inputs); both are part of what the dataset is, so the fingerprint covers them.
    grids: dict[str, dict] = field(default_factory=dict)
    grid_policy: dict | None = None

    def to_json(self) -> dict:
        out = {
            "format_version": self.format_version, "source": self.source, "seed": self.seed,
            "features": self.features, "noise": self.noise,
            "scenes": [{"name": n, "room_type": r} for n, r in self.scenes.items()], "build": self.build,
        }
        if self.grid_policy is not None:
            out["grid_policy"] = self.grid_policy
        if self.grids:
            out["grids"] = {n: self.grids[n] for n in self.scenes if n in self.grids}
        return out

    def grid_source(self, scene: str) -> str | None:
        """The recorded source of a scene's cells (None when the manifest does not say)."""
        rec = self.grids.get(scene)
        return str(rec["source"]) if rec and "source" in rec else None

    @classmethod
    def from_json(cls, d: object, path: str | Path) -> "Manifest":
        """Validate and build; any missing or wrong field is a ``DatasetError`` naming it."""
        if not isinstance(d, dict):
            raise DatasetError(path, "", "the manifest must be a JSON object")

        def need(key: str, kind: type | tuple[type, ...]) -> object:
            if key not in d:
                raise DatasetError(path, key, "missing")
            if not isinstance(d[key], kind) or isinstance(d[key], bool) and kind is int:
                raise DatasetError(path, key, f"must be {getattr(kind, '__name__', kind)}, got {d[key]!r:.60}")
            return d[key]

        version = need("format_version", int)
        if version > MANIFEST_VERSION:
            raise DatasetError(path, "format_version", f"version {version} is newer than this mtnav reads "
                               f"({MANIFEST_VERSION}); update mtnav")
        features = need("features", str)
        if features not in FEATURE_KINDS:
            raise DatasetError(path, "features", f"must be one of {FEATURE_KINDS}, got {features!r}")
        scenes: dict[str, str] = {}
        for i, s in enumerate(need("scenes", list)):
            if not isinstance(s, dict) or not isinstance(s.get("name"), str) or not isinstance(s.get("room_type"), str):
                raise DatasetError(path, f"scenes[{i}]", "want {\"name\": str, \"room_type\": str}")
            if s["room_type"] not in ROOM_TYPES + (ROBOTHOR_ROOM,):
                raise DatasetError(path, f"scenes[{i}]", f"unknown room type {s['room_type']!r}")
            if s["name"] in scenes:
                raise DatasetError(path, f"scenes[{i}]", f"scene {s['name']!r} listed twice")
            scenes[s["name"]] = s["room_type"]
        grids = d.get("grids") or {}
        if not isinstance(grids, dict) or not all(isinstance(v, dict) and isinstance(v.get("source"), str)
                                                  for v in grids.values()):
            raise DatasetError(path, "grids", "want {scene: {\"source\": str, ...}}")
        unknown = sorted(set(grids) - set(scenes))
        if unknown:
            raise DatasetError(path, "grids", f"grid sources for scenes the manifest does not list: {unknown[:3]}")
        policy = d.get("grid_policy")
        if policy is not None and not isinstance(policy, dict):
            raise DatasetError(path, "grid_policy", f"must be an object, got {policy!r:.60}")
        return cls(source=str(need("source", str)), seed=int(need("seed", int)), scenes=scenes, features=features,
                   noise=dict(d.get("noise") or {}), build=dict(d.get("build") or {}), format_version=version,
                   grids={k: dict(v) for k, v in grids.items()}, grid_policy=policy)


def write_manifest(root: str | Path, manifest: Manifest) -> None:
    dump_json(Path(root) / MANIFEST_FILE, manifest.to_json(), indent=1)


def read_manifest(root: str | Path) -> Manifest | None:
    """The dataset's manifest, or None for a dataset without one (downloaded data)."""
    path = Path(root) / MANIFEST_FILE
    if not path.exists():
        return None
    return Manifest.from_json(load_json(path), path)


def dataset_fingerprint(root: str | Path) -> str:
    """A short id of what a dataset is (source, seed, noise, features, scenes), for telling datasets apart.

    Results and runs record it, so a checkpoint trained on one dataset is never reported as if it were trained on
    another. A dataset without a manifest (downloaded data) is identified by its scene folders.
    """
    import hashlib
    import json

    root = Path(root)
    manifest = read_manifest(root)
    if manifest is None:
        ident: object = {"scenes": sorted(p.name for p in root.iterdir() if p.is_dir() and p.name != "test_val_split")}
    else:
        ident = {k: v for k, v in manifest.to_json().items() if k != "build"}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


__all__ = ["MANIFEST_FILE", "MANIFEST_VERSION", "FEATURE_KINDS", "Manifest", "write_manifest", "read_manifest",
           "dataset_fingerprint"]
