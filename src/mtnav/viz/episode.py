"""A recorded episode (``evaluate(..., record=True)``) read back for drawing, checked once here.

The drawings and the summary all read the same fields, so a results file recorded without ``record=True`` or
edited by hand fails here with a message naming the episode, not as an index error inside matplotlib.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mtnav.env.metrics import NEVER
from mtnav.errors import MtnavError
from mtnav.offline.keys import parse_key
from mtnav.world.scene import Scene

# Colour maps per thinking: sequential, so an arrow's depth reads as the activation (the paper's Figure 6).
THINKING_CMAPS: dict[str, str] = {"intuition": "Greys", "search": "Reds", "navigation": "Greens",
                                  "exploration": "Oranges", "obstacle": "Purples"}
_SPARE_CMAPS = ("Blues", "YlOrBr", "PuRd", "BuGn")


def thinking_cmap(name: str, order: int = 0) -> str:
    """The matplotlib colour map of a thinking (a spare one, by position, for names the paper lacks)."""
    return THINKING_CMAPS.get(name, _SPARE_CMAPS[order % len(_SPARE_CMAPS)])


class RecordingError(MtnavError, ValueError):
    """An episode dict without (valid) per-step data."""


@dataclass
class RecordedEpisode:
    """One episode's metrics and steps: ``poses`` (L+1, 4) from the keys; activations (L,) per thinking."""

    episode_id: str
    scene: str
    target: str
    success: bool
    spl: float
    first_seen: int
    keys: list[str]
    actions: np.ndarray
    collided: np.ndarray
    detected: list[list[str]]
    target_conf: np.ndarray
    activations: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(self.actions)

    @property
    def poses(self) -> np.ndarray:
        return np.array([parse_key(k) for k in self.keys], dtype=np.float64)

    @classmethod
    def from_dict(cls, ep: dict[str, Any], where: str = "results") -> "RecordedEpisode":
        """Parse one entry of a results JSON's ``episodes``; a clear error when it was not recorded."""
        eid = ep.get("episode_id", "?")
        steps = ep.get("steps")
        if not isinstance(steps, dict):
            raise RecordingError(f"{where}: episode {eid} has no per-step data (evaluate with record=True)")
        try:
            keys = list(steps["keys"])
            actions = np.asarray(steps["actions"], dtype=np.int64)
            collided = np.asarray(steps["collided"], dtype=bool)
            detected = [list(d) for d in steps.get("detected", [[] for _ in actions])]
            conf = np.asarray(steps.get("target_conf", [0.0] * len(actions)), dtype=np.float64)
            acts = {str(k): np.asarray(v, dtype=np.float64) for k, v in (steps.get("activations") or {}).items()}
        except (KeyError, TypeError, ValueError) as e:
            raise RecordingError(f"{where}: episode {eid}: malformed steps ({type(e).__name__}: {e})") from None
        n = len(actions)
        if n < 1 or len(keys) != n + 1 or len(collided) != n or len(detected) != n or len(conf) != n:
            raise RecordingError(f"{where}: episode {eid}: steps want L actions, collided, detected and "
                                 f"L + 1 keys (got {n} actions, {len(keys)} keys)")
        for name, values in acts.items():
            if values.shape != (n,):
                raise RecordingError(f"{where}: episode {eid}: activations[{name}] has {values.size} values, "
                                     f"want one per action ({n})")
        spl = ep.get("spl")
        first_seen = ep.get("first_seen", NEVER)
        return cls(episode_id=str(eid), scene=str(ep.get("scene", "?")), target=str(ep.get("target", "?")),
                   success=bool(ep.get("success")), spl=math.nan if spl is None else float(spl),
                   first_seen=NEVER if first_seen is None else int(first_seen), keys=keys, actions=actions,
                   collided=collided, detected=detected, target_conf=conf, activations=acts)

    def goal_ids(self, scene: Scene) -> list[str]:
        """objectIds of the target's instances in ``scene``: highlighted on the maps."""
        return [o.object_id for o in scene.objects if o.object_type == self.target]




def scene_map(data: Any) -> Scene:
    """The ``Scene`` to draw a dataset scene with: its scene.json, else one made from the field's files."""
    from mtnav.viz.scene_map import scene_from_ids

    return data.scene_description() or scene_from_ids(data)
