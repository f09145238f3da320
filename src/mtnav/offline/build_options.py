"""What a dataset build is asked for (:class:`BuildOptions`) and what it did (:class:`BuildReport`).

Apart from the build itself so that both builders, from scene layouts (:mod:`mtnav.offline.build`) and from the
live simulator (:mod:`mtnav.offline.build_live`), share them without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mtnav.constants import ITHOR_SCENES, ROBOTHOR_TRAIN, ROBOTHOR_VAL, ROOM_TYPES, room_type_of, scenes_for_split
from mtnav.errors import OptionError
from mtnav.offline.grid_info import summarize_sources
from mtnav.perception.noise import NoiseModel
from mtnav.perception.visibility import VISIBILITY_RULES
from mtnav.world.grid_sources import GRID_MODES

SOURCES = ("thor", "procedural", "live")
SCENE_GROUPS: dict[str, tuple[str, ...]] = {
    "ithor": ITHOR_SCENES,
    "robothor": ROBOTHOR_TRAIN + ROBOTHOR_VAL,
    "all": ITHOR_SCENES + ROBOTHOR_TRAIN + ROBOTHOR_VAL,
    **{room: tuple(s for s in ITHOR_SCENES if room_type_of(s) == room) for room in ROOM_TYPES},
    **{split: tuple(scenes_for_split(split)) for split in ("train", "val", "test")},
}


@dataclass
class BuildOptions:
    """What to build. ``scenes`` are names or group names (``SCENE_GROUPS``); None = the source's default."""

    source: str = "thor"
    scenes: list[str] | None = None
    seed: int = 0
    reachable: Path | None = None  # thor: {scene: [[x, z], ...]}, used as given (wins over everything)
    grids: str = "auto"  # thor: auto | real | reconstructed (world.grid_sources)
    visibility: str = "capsule"  # the success map's range rule: capsule (the simulator's) | sphere (perception.visibility)
    alfworld: Path | None = None  # thor: the alfworld wheel or an unpacked folder; None = the cache (or download)
    free_cells: Path | None = None  # thor: {scene: [[x, z], ...]} known free (RoboTHOR walls)
    download: bool = True  # thor: may fetch the alfworld wheel into the cache
    dense: bool = False
    count: int = 8  # procedural: scenes per room type
    room_types: tuple[str, ...] | None = None  # procedural
    episodes_per_scene: int = 200
    workers: int | None = None
    weights: Path | None = None  # live: ResNet-18 weights
    detr: Path | None = None  # live: DETR model folder
    noise: NoiseModel = field(default_factory=NoiseModel)

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise OptionError(f"--source: unknown source {self.source!r}; choose one of {', '.join(SOURCES)}")
        if self.seed < 0:
            raise OptionError(f"--seed must be >= 0, got {self.seed}")
        if self.episodes_per_scene < 0:
            raise OptionError("--episodes-per-scene must be >= 0")
        if self.count < 1:
            raise OptionError("--count must be >= 1")
        if self.grids not in GRID_MODES:
            raise OptionError(f"--grids: unknown mode {self.grids!r}; choose one of {', '.join(GRID_MODES)}")
        if self.visibility not in VISIBILITY_RULES:
            raise OptionError(f"--visibility: unknown rule {self.visibility!r}; choose one of "
                              f"{', '.join(VISIBILITY_RULES)}")
        if self.workers is not None and self.workers < 1:
            raise OptionError(f"--workers must be >= 1, got {self.workers}")


@dataclass
class BuildReport:
    root: Path
    built: list[str]
    skipped: list[str]
    episodes: dict[str, int]
    seconds: float
    states: int = 0
    grids: dict[str, dict] = field(default_factory=dict)  # scene -> its grid record (manifest's "grids")

    def summary(self) -> str:
        size = sum(p.stat().st_size for p in self.root.rglob("*") if p.is_file())
        eps = ", ".join(f"{k} {v}" for k, v in sorted(self.episodes.items())) or "none"
        grids = summarize_sources(self.grids) if self.grids else ""
        return (f"{self.root}: built {len(self.built)} scene(s) ({self.states} states), skipped "
                f"{len(self.skipped)} already complete, in {self.seconds:.1f} s; episodes: {eps}; "
                f"{size / 2**20:.1f} MB on disk" + (f"\n{grids}" if grids else ""))




__all__ = ["SOURCES", "SCENE_GROUPS", "BuildOptions", "BuildReport"]
