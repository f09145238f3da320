"""``ObjectNavEnv``: the offline object-navigation task of the field as a Gymnasium environment.

Protocol (peers.md §2): six actions; Done always ends the episode ("strict Done") and succeeds when some instance
of the goal class is visible from the current state; a move that is not an edge of the graph is a collision and
the state stays; episodes are truncated after 30 steps when training and 100 (200 in living rooms) when
evaluating. Every step is a few array lookups plus the feature expansion of one state; the per-episode record
(actions, states, collisions, first frame that saw the target) is scored by :mod:`mtnav.env.metrics` when the
episode ends and returned as ``info["episode_metrics"]`` (not ``"episode"``, which Gymnasium's
``RecordEpisodeStatistics`` writes and must find free).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from mtnav.constants import DONE, NUM_ACTIONS, TARGET_CLASSES
from mtnav.contracts import BOX_COLUMNS, CONFIDENCE_COLUMN, OBJECTS_SHAPE, TARGET_INDICATOR_COLUMN
from mtnav.config.task import TaskConfig
from mtnav.env.embeddings import embedding_table
from mtnav.env.episodes import EpisodeSpec, check_episode, sample_training_episode
from mtnav.env.memory import AgentMemory
from mtnav.env.metrics import NEVER, EpisodeRecord, episode_metrics
from mtnav.env.zeroshot import ZeroShotView
from mtnav.config.options import ENV_SEED_LIMIT, check_seed
from mtnav.env.protocol import episode_record, outcome, seen_at_start
from mtnav.env.scenes import SceneProvider, TaskScene
from mtnav.env.sensors import AddedSensors
from mtnav.env.spaces import action_space, observation_space
from mtnav.env.transition import transition

RESET_OPTIONS = ("episode", "scene", "start", "target", "training_episode")
_ONE = np.ones(1, np.float32)  # last_action_success values, copied into each observation
_ZERO = np.zeros(1, np.float32)
_ONE_HOT = np.eye(len(TARGET_CLASSES), dtype=np.float32)  # the objects' target column of each class


def check_action(action: Any) -> int:
    """The action as an int in 0..5, or a clear error (floats, arrays of several values, out of range)."""
    if isinstance(action, np.ndarray) and action.size == 1:
        action = action.reshape(()).item()
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
        raise ValueError(f"action must be an integer in 0..{NUM_ACTIONS - 1}, got {action!r}")
    a = int(action)
    if not 0 <= a < NUM_ACTIONS:
        raise ValueError(f"action must be in 0..{NUM_ACTIONS - 1} (MoveAhead..Done), got {a}")
    return a


def check_actions(actions: Any, active: np.ndarray) -> np.ndarray:
    """A vector env's actions as int64, one per env; an inactive env's action is ignored (0)."""
    a = np.asarray(actions)
    n = len(active)
    if a.shape != (n,):
        raise ValueError(f"actions must have shape ({n},), got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"actions must be integers in 0..{NUM_ACTIONS - 1}, got dtype {a.dtype}")
    a = a.astype(np.int64)
    bad = active & ((a < 0) | (a >= NUM_ACTIONS))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"action of env {i} must be in 0..{NUM_ACTIONS - 1} (MoveAhead..Done), got {a[i]}")
    return np.where(active, a, 0)


class ObjectNavEnv(gym.Env):
    """One agent navigating to an object class in offline scenes.

    ``scenes``: an ``OfflineDataset`` or a mapping scene name → ``SceneData``. ``train_scenes``: the scenes
    episodes are drawn from when no list or option names one (default: the training split). ``episodes``: in eval
    mode, the episodes that successive resets run, in order (a reset with a seed starts again at the first).
    ``embeddings``: (22, E) array or class name → vector, adds ``target_embedding``.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenes: Any, *, config: TaskConfig | None = None, train_scenes: Sequence[str] | None = None,
                 episodes: Sequence[EpisodeSpec] | None = None, embeddings: Any = None,
                 sensors: Sequence[str] = ()) -> None:
        super().__init__()
        self.config = config or TaskConfig()
        self.scenes = scenes if isinstance(scenes, SceneProvider) else SceneProvider(scenes)
        self.train_scenes = self.scenes.select(train_scenes)
        if not self.train_scenes:
            raise ValueError("no scenes to draw episodes from")
        self._episodes = list(episodes) if episodes is not None else None
        self._next_episode = 0
        self._embeddings = embedding_table(embeddings) if embeddings is not None else None
        self.zero_shot: ZeroShotView | None = None  # set_zero_shot(): a zero-shot model's view of its target
        dim = None if self._embeddings is None else self._embeddings.shape[1]
        self.added = AddedSensors(sensors, 1)
        self.observation_space = observation_space(self.config.resolved_memory, dim, sensors=self.added.names)
        self.action_space = action_space()
        self.memory = AgentMemory(1, self.config.resolved_memory)
        self.training_episodes = 0  # training episodes started: the clock of the R_MA schedule
        self._done = True
        self._scene: TaskScene | None = None

    # ---------------------------------------------------------------- episode choice
    def _choose(self, options: Mapping[str, Any]) -> EpisodeSpec:
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {', '.join(unknown)}: choose from {', '.join(RESET_OPTIONS)}")
        if "episode" in options:
            if not isinstance(options["episode"], EpisodeSpec):
                kind = type(options["episode"]).__name__
                raise ValueError(f"reset option episode must be an EpisodeSpec, got {kind}")
            return options["episode"]
        if "scene" in options or "start" in options or "target" in options:
            missing = [k for k in ("scene", "start", "target") if k not in options]
            if missing:
                raise ValueError(f"reset options scene, start and target go together; missing {', '.join(missing)}")
            target = options["target"]
            if isinstance(target, str):
                if target not in TARGET_CLASSES:
                    raise ValueError(f"reset option target: unknown class {target!r}")
                target = TARGET_CLASSES.index(target)
            return EpisodeSpec(str(options["scene"]), int(options["start"]), int(target))
        if self.config.mode == "eval" and self._episodes is not None:
            if self._next_episode >= len(self._episodes):
                raise RuntimeError(f"all {len(self._episodes)} evaluation episodes have been run")
            spec = self._episodes[self._next_episode]
            self._next_episode += 1
            return spec
        return sample_training_episode(self.np_random, self.scenes, self.train_scenes, self.config.goals)

    # ---------------------------------------------------------------- gymnasium API
    def set_meta_ability_episodes(self, episodes: int | None) -> None:
        """Close (or move) the R_MA window, as :meth:`VectorObjectNavEnv.set_meta_ability_episodes` does."""
        rewards = dataclasses.replace(self.config.rewards, meta_ability_episodes=episodes)
        self.config = dataclasses.replace(self.config, rewards=rewards)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start the next episode; ``seed`` also restarts an evaluation list at its first episode, so that the
        same seed always gives the same episode and observation (Gymnasium's promise), on every split."""
        if seed is not None:
            seed = check_seed(seed, "reset(seed=...)", ENV_SEED_LIMIT)
        super().reset(seed=seed)
        if seed is not None:
            self._next_episode = 0
        options = dict(options or {})
        spec = self._choose(options)
        scene = self.scenes[spec.scene]
        check_episode(scene, spec)
        cfg = self.config
        if cfg.mode == "train":
            k = int(options.get("training_episode", self.training_episodes))
            self._meta = cfg.rewards.meta_ability_active(k)
            self.training_episodes = k + 1
        else:
            self._meta = False
        self._scene, self._spec, self._target = scene, spec, spec.target
        self._dist_row = scene.dist[spec.target]
        self._vis_col = scene.class_visible[:, spec.target]
        self._succ = scene.succ
        self._poses = scene.poses
        self._target_column = _ONE_HOT[spec.target]
        self._origin = np.array([scene.poses[spec.start, 0], scene.poses[spec.start, 1], 0, 0], np.float32)
        self._max_steps = cfg.max_steps(scene.room_type)
        self._state = spec.start
        self._actions: list[int] = []
        self._states: list[int] = [spec.start]
        self._collided: list[bool] = []
        self._visited = {spec.start}
        self._reward_sum = 0.0
        self._first_seen = NEVER
        self._done = False
        obs, box, conf, pose = self._observe(spec.start, True)
        self.memory.reset_one(0, pose, box, conf)
        obs.update(self.memory.arrays(0))
        self.added.begin([0])
        obs.update(self._sensed(True, pose, 0))
        if seen_at_start(self.config, float(self._truth), bool(self._vis_col[spec.start])):
            self._first_seen = 0
        self._t0 = time.perf_counter()
        return obs, self._info(False, False)

    def step(self, action: Any):
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset() first")
        a = action if type(action) is int and 0 <= action < NUM_ACTIONS else check_action(action)
        s = self._state
        nxt, failed, done_ok = transition(self._succ, self._scene.class_visible, s, a, self._target)
        ns, collided, success = int(nxt), bool(failed), bool(done_ok)
        obs, box, conf, pose = self._observe(ns, not collided)
        located = self._first_seen != NEVER
        t = len(self._actions) + 1
        dist = self._dist_row  # Python scalars in: the protocol's arithmetic stays cheap
        out = outcome(self.config, self._meta, a, collided, success, ns in self._visited, float(conf),
                      bool(self._vis_col[ns]), located, int(dist[s]), int(dist[ns]), t, self._max_steps,
                      None if self.zero_shot is None else float(self._truth))
        self._visited.add(ns)
        self.memory.observe_one(0, pose, box, conf, out.bump)
        obs.update(self.memory.arrays(0))
        self.added.acted(slice(None), a)
        obs.update(self._sensed(not collided, pose, t))
        if not located and out.seen:
            self._first_seen = t
        reward = float(out.reward)
        self._reward_sum += reward
        self._actions.append(a)
        self._states.append(ns)
        self._collided.append(collided)
        self._state = ns
        terminated, truncated = a == DONE, bool(out.truncated)
        info = self._info(collided, success)
        if terminated or truncated:
            self._done = True
            info["episode_metrics"] = episode_metrics(self.record(success), self.config.collisions)
        return obs, reward, terminated, truncated, info

    # ---------------------------------------------------------------- pieces
    def set_zero_shot(self, view: ZeroShotView | None) -> None:
        """Show the agent its targets as a zero-shot model sees them (:mod:`mtnav.env.zeroshot`); None: as MT."""
        self.zero_shot = view

    def _observe(self, state: int, last_ok: bool):
        """The observation of ``state`` without the memories, and the target's box, confidence and pose."""
        data = self._scene.data
        objects = np.empty(OBJECTS_SHAPE, np.float32)
        objects[:, :TARGET_INDICATOR_COLUMN] = data.object_matrix(state)[0]
        objects[:, TARGET_INDICATOR_COLUMN] = self._target_column
        pose = self._poses[state] - self._origin
        obs = {
            "image": data.resnet(state)[0],
            "objects": objects,
            "target": np.int64(self._target),
            "pose": pose,
            "last_action_success": (_ONE if last_ok else _ZERO).copy(),
        }
        if self._embeddings is not None:
            obs["target_embedding"] = self._embeddings[self._target].copy()
        row = objects[self._target]
        self._truth = row[CONFIDENCE_COLUMN]  # the ground truth, for the metrics' "seen"
        if self.zero_shot is not None:  # the zero-shot model's own target signal (mtnav.env.zeroshot)
            conf, box = self.zero_shot.apply(objects[None], np.array([self._target]))
            return obs, box[0], conf[0], pose
        return obs, row[BOX_COLUMNS], row[CONFIDENCE_COLUMN], pose  # conf stays float32, as batched

    def _sensed(self, moved: bool, pose: np.ndarray, steps: int) -> dict[str, np.ndarray]:
        """The added sensors' values (:mod:`mtnav.contracts.sensors`), computed as the vector env's batch of one."""
        if not self.added:
            return {}
        values = self.added.observe(slice(None), np.array([moved]), pose[None], np.array([steps]))
        return {k: v[0, ...] for k, v in values.items()}  # a 0-d array, not a scalar, for a () shape

    def _info(self, collided: bool, success: bool) -> dict[str, Any]:
        """Privileged facts for metrics and logging only; none of it is in the observation."""
        return {"scene": self._spec.scene, "episode_id": self._spec.episode_id, "state": self._state,
                "target_name": TARGET_CLASSES[self._target], "distance": int(self._dist_row[self._state]),
                "collided": collided, "success": success, "seen": self._first_seen != NEVER}

    def record(self, success: bool) -> EpisodeRecord:
        """The current episode's record (used when it ends)."""
        return episode_record(self._scene, self._target, self._spec.start, np.array(self._actions),
                              np.array(self._states), np.array(self._collided), success, self._first_seen,
                              self._reward_sum, time.perf_counter() - self._t0, self._spec.episode_id)

    def optimal_action(self) -> int:
        """The oracle's action (privileged; for baselines only): Done when visible, else a shortest-path move."""
        if self._done:
            raise RuntimeError("optimal_action() after the episode ended: call reset() first")
        scene = self._scene
        return int(optimal_moves(scene.succ, scene.dist, np.array([self._state]), np.array([self._target]))[0])


def optimal_moves(succ: np.ndarray, dist: np.ndarray, states: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Done where the target is visible, else the lowest move that shortens the path by one node.

    Computed from ``dist`` and ``succ`` (not a stored optimal-action file), so an oracle's length always equals the
    best length the metrics use.
    """
    d = dist[targets, states].astype(np.int64)
    nxt = succ[states]  # (B, 5)
    d_next = np.where(nxt >= 0, dist[targets[:, None], np.maximum(nxt, 0)], -1)
    good = (d_next == (d - 1)[:, None]) & (d_next >= 1)
    if np.any(d < 1) or np.any((d > 1) & ~good.any(axis=1)):
        raise ValueError("no shortest-path move from some state: the target is unreachable or dist is not a "
                         "shortest-path table")
    return np.where(d == 1, DONE, np.argmax(good, axis=1))
