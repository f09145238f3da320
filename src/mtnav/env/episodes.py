"""Episodes of the task: what one is, how training draws one, and how resolved evaluation lists become runnable.

Training (peers.md §2): a random training scene, a random start state at horizon 0, a goal type among the classes
that can be reached and seen from that start. Evaluation episodes come from the offline layer's lists
(``OfflineDataset.episodes`` / ``resolve``, which snaps old starts and resolves goals by type); here they only
become state and class indices.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mtnav.constants import CLASS_INDEX, TARGET_CLASSES
from mtnav.env.scenes import SceneProvider, TaskScene


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: scene, start state index, target class index (and an id that results carry)."""

    scene: str
    start: int
    target: int
    episode_id: str = ""

    @property
    def target_name(self) -> str:
        return TARGET_CLASSES[self.target]


def sample_training_episode(rng: np.random.Generator, scenes: SceneProvider, names: Sequence[str],
                            goals: str = "instance") -> EpisodeSpec:
    """A peers-style training episode: uniform scene, uniform start (horizon 0), then a goal among the target
    classes reachable from it: drawn per visible instance (``goals="instance"``, the peers' episode code: a class
    with three mugs in view is three times as likely as one with one) or uniformly per class (``"class"``)."""
    for _ in range(100):
        scene = scenes[names[int(rng.integers(len(names)))]]
        if len(scene.start_states):
            break
    else:
        raise ValueError(f"no training scene among {len(names)} has a start state from which a target is reachable")
    start = int(scene.start_states[int(rng.integers(len(scene.start_states)))])
    return EpisodeSpec(scene.name, start, draw_goal(rng, scene.reachable_classes[start], scene.goal_instances, goals))


def draw_goal(rng: np.random.Generator, reachable: np.ndarray, instances: np.ndarray, goals: str) -> int:
    """One goal class among ``reachable`` (22,) bool: weighted by ``instances`` (22,) or uniform per class."""
    candidates = np.flatnonzero(reachable)
    if goals == "class":
        return int(candidates[int(rng.integers(len(candidates)))])
    weights = np.maximum(np.asarray(instances)[candidates], 1).astype(np.float64)  # reachable means seen
    return int(rng.choice(candidates, p=weights / weights.sum()))


def check_episode(scene: TaskScene, spec: EpisodeSpec) -> None:
    """Raise a clear error for an episode the task cannot score, instead of running it with wrong metrics."""
    where = f"episode {spec.episode_id or spec}"
    if not 0 <= spec.start < scene.num_states:
        raise ValueError(f"{where}: start state {spec.start} is not a state of {scene.name} "
                         f"(0..{scene.num_states - 1})")
    if not 0 <= spec.target < len(TARGET_CLASSES):
        raise ValueError(f"{where}: target class index {spec.target} is not in 0..{len(TARGET_CLASSES) - 1}")
    if not scene.visible_classes[spec.target]:
        raise ValueError(f"{where}: {spec.target_name} is visible from no state of {scene.name}")
    if scene.dist[spec.target, spec.start] < 1:
        raise ValueError(f"{where}: {spec.target_name} cannot be reached from state {spec.start} of {scene.name}")


def spec_from_episode(episode, scenes: SceneProvider, episode_id: str = "") -> EpisodeSpec:
    """An offline ``Episode`` (scene, start key, goal type), already resolved, as indices; checked."""
    scene = scenes[episode.scene]
    index = getattr(scene.data, "index", None)
    if index is None or episode.state not in index:
        raise ValueError(f"episode {episode_id}: start {episode.state!r} is not a state of {episode.scene} "
                         "(resolve the list against the dataset first)")
    if episode.goal_object_type not in CLASS_INDEX:
        raise ValueError(f"episode {episode_id}: goal {episode.goal_object_type!r} is not one of the 22 classes")
    spec = EpisodeSpec(episode.scene, int(index[episode.state]), CLASS_INDEX[episode.goal_object_type], episode_id)
    check_episode(scene, spec)
    return spec
