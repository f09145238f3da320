"""A scene as the task needs it: the reader's arrays, checked once, plus what episodes are drawn from.

The env works with any object that has the reader's ``SceneData`` fields (``poses``, ``succ``, ``class_visible``,
``dist``, and the features ``resnet(states)`` / ``object_matrix(states)``), so a test can build one from arrays.
Scenes come from a *provider*: an ``OfflineDataset`` or any mapping from scene name to such an object.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from mtnav.constants import NUM_CLASSES, NUM_MOVES, room_type_of
from mtnav.errors import UnknownNameError
from mtnav.offline.splits import split_of

START_HORIZON = 0  # training episodes start looking straight ahead, as the peers' do


@dataclass
class TaskScene:
    """One scene's arrays for the task; ``data`` keeps the features (``resnet``, ``object_matrix``)."""

    name: str
    room_type: str
    data: Any  # the SceneData: features via data.resnet(states) / data.object_matrix(states)
    poses: np.ndarray  # (S, 4) float32
    succ: np.ndarray  # (S, 5) int32
    class_visible: np.ndarray  # (S, 22) bool
    dist: np.ndarray  # (22, S) int16, nodes; -1 unreachable

    @classmethod
    def from_data(cls, name: str, data: Any) -> "TaskScene":
        """Check the reader's arrays once, so that a bad scene fails here and not as a wrong metric later."""
        try:
            poses = np.asarray(data.poses, dtype=np.float32)
            succ = np.asarray(data.succ, dtype=np.int32)
            vis = np.asarray(data.class_visible, dtype=bool)
            dist = np.asarray(data.dist, dtype=np.int16)
        except AttributeError as e:
            raise ValueError(f"scene {name}: not a SceneData (missing {e.name!r})") from None
        s = len(poses)
        for field, arr, shape in (("poses", poses, (s, 4)), ("succ", succ, (s, NUM_MOVES)),
                                  ("class_visible", vis, (s, NUM_CLASSES)), ("dist", dist, (NUM_CLASSES, s))):
            if arr.shape != shape:
                raise ValueError(f"scene {name}: {field} has shape {arr.shape}, want {shape}")
        if s == 0:
            raise ValueError(f"scene {name}: no states")
        if succ.min() < -1 or succ.max() >= s:
            raise ValueError(f"scene {name}: succ holds a state index outside -1..{s - 1}")
        if np.any((dist == 1) != vis.T):
            raise ValueError(f"scene {name}: dist must be 1 exactly at the states that see the class")
        room = getattr(data, "room_type", None) or _room_type(name)
        return cls(name=name, room_type=room, data=data, poses=poses, succ=succ, class_visible=vis, dist=dist)

    @property
    def num_states(self) -> int:
        return len(self.poses)

    @cached_property
    def reachable_classes(self) -> np.ndarray:
        """(S, 22) bool: the classes whose success states can be reached from each state."""
        return (self.dist >= 1).T

    @cached_property
    def visible_classes(self) -> np.ndarray:
        """(22,) bool: the classes seen from some state (checked at every reset, so computed once)."""
        return self.class_visible.any(axis=0)

    @cached_property
    def goal_instances(self) -> np.ndarray:
        """(22,) int: the instances of each target class seen from some state, the weight the peers' episode code
        gives a class when it draws a goal (a uniform pick among the scene's visible instances of target types).
        A scene that gives only per-class visibility counts 1 for each visible class."""
        visible = getattr(self.data, "object_visible", None)
        classes = getattr(self.data, "object_class", None)
        if visible is None or classes is None:
            return self.visible_classes.astype(np.int64)
        classes = np.asarray(classes)
        seen = np.asarray(visible, dtype=bool).any(axis=0) & (classes >= 0)
        return np.bincount(classes[seen], minlength=NUM_CLASSES)[:NUM_CLASSES].astype(np.int64)

    @cached_property
    def start_states(self) -> np.ndarray:
        """States a training episode may start from: horizon 0 and some target class reachable."""
        ok = (np.rint(self.poses[:, 3]) == START_HORIZON) & self.reachable_classes.any(1)
        return np.flatnonzero(ok)


def _room_type(name: str) -> str:
    try:
        return room_type_of(name)
    except ValueError:
        return "unknown"


class SceneProvider:
    """Scene names and lazily loaded :class:`TaskScene` objects, from an ``OfflineDataset`` or a mapping."""

    def __init__(self, source: Any) -> None:
        self._source = source
        self._loaded: dict[str, TaskScene] = {}
        self._split: Callable[[str], list[str]] | None = None
        if isinstance(source, Mapping):
            self._names = sorted(str(k) for k in source)
            self._load: Callable[[str], Any] = source.__getitem__
        elif hasattr(source, "open_scene") and hasattr(source, "scenes"):
            self._names = list(source.scenes)
            self._load = source.open_scene
            self._split = getattr(source, "split_scenes", None)
        else:
            raise TypeError("scenes must be an OfflineDataset or a mapping of scene name -> SceneData, "
                            f"got {type(source).__name__}")

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def __getitem__(self, name: str) -> TaskScene:
        scene = self._loaded.get(name)
        if scene is None:
            if name not in self._names:
                raise UnknownNameError(f"unknown scene {name!r}: the dataset has {len(self._names)} scenes "
                               f"({', '.join(self._names[:5])}{', ...' if len(self._names) > 5 else ''})")
            scene = self._loaded[name] = TaskScene.from_data(name, self._load(name))
        return scene

    def split(self, split: str) -> list[str]:
        """The scenes of a split: the dataset's own account (its manifest) when it has one, else the field's
        naming (iTHOR floorplans 1-20 train, odd 21-29 val, even 22-30 test)."""
        if self._split is not None:
            return list(self._split(split))
        return [n for n in self._names if split_of(n) == split]

    def select(self, names: Sequence[str] | None) -> list[str]:
        """The given scene names, each checked to exist; None gives the training split (as the peers train)."""
        if names is None:
            train = self.split("train")
            if not train:
                raise ValueError(f"no training scene among the {len(self._names)} scenes "
                                 f"({', '.join(self._names[:4])}{', ...' if len(self._names) > 4 else ''}): "
                                 "name the scenes to draw episodes from (train_scenes=...)")
            return train
        missing = [n for n in names if n not in self._names]
        if missing:
            raise UnknownNameError(f"unknown scene(s) {', '.join(missing)}: not in the dataset")
        return list(names)
