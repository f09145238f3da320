"""``VectorObjectNavEnv``: N episodes of the task stepped together in one process with numpy.

The scenes' arrays are concatenated into one global state space (:class:`SceneBank`), so a step is a few
gathers over N states; the ResNet maps of the N new states are expanded in one call for the whole batch
(compact scenes sharing their tables; else one ``resnet`` call per scene) and their object matrices with one
``object_matrix`` call per scene present in the batch. Memories are one batched :class:`AgentMemory`.

Autoreset is Gymnasium's ``SAME_STEP`` mode: an environment whose episode ends is reset within the same
``step``; the observation returned is the new episode's first, the last one is in ``info["final_obs"]``, and
the episode's figures are in ``info["episode_metrics"]`` (arrays: ``r``, ``l``, ``t`` as Gymnasium's
``RecordEpisodeStatistics`` names them, plus the metrics; NaN where no episode ended or a metric is undefined) with
the mask ``info["_episode_metrics"]``, and each ended episode's full metric dict in ``info["episode_records"]``
(``"episode"`` is left to Gymnasium's ``RecordEpisodeStatistics``). ``sensors``: added sensors to give.

In eval mode with an episode list, resets take the list's episodes in order; an environment left without one
becomes inactive (``info["active"]`` False, zero observation and reward, its actions ignored).

With ``cells=True`` (compact scenes only; ``None``: where the scenes allow it) the observation holds
``image_cells`` (49,) int64 instead of ``image``: the map is ``env.image_table[image_cells]``, cell-major (a blank
map points at the table's zero row). Nothing else changes; it is the factored form the trainer feeds a model
whose image thinkings only apply linear maps to the image (issue #12).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mtnav.constants import DONE
from mtnav.contracts import BOX_COLUMNS, CONFIDENCE_COLUMN, OBJECTS_SHAPE, RESNET_SHAPE, TARGET_INDICATOR_COLUMN
from mtnav.env.bank import SceneBank, empty_maps_like
from mtnav.config.task import TaskConfig
from mtnav.env.embeddings import embedding_table
from mtnav.env.episodes import EpisodeSpec, check_episode, sample_training_episode
from mtnav.env.memory import AgentMemory
from mtnav.env.zeroshot import ZeroShotView
from mtnav.config.options import ENV_SEED_LIMIT, check_seed
from mtnav.env.metrics import NEVER
from mtnav.env.protocol import outcome, seen_at_start
from mtnav.env.scenes import SceneProvider
from mtnav.env.sensors import AddedSensors
from mtnav.env.spaces import action_space, observation_space
from mtnav.env.transition import transition
from mtnav.env.task import check_actions, optimal_moves
from mtnav.env.vector_book import EpisodeBook
from mtnav.perception.features import N_CELLS


class VectorObjectNavEnv(EpisodeBook, VectorEnv):
    """``num_envs`` agents; the arguments are :class:`~mtnav.env.task.ObjectNavEnv`'s."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, scenes: Any, num_envs: int, *, config: TaskConfig | None = None,
                 train_scenes: Sequence[str] | None = None, episodes: Sequence[EpisodeSpec] | None = None,
                 embeddings: Any = None, cells: bool | None = False, sensors: Sequence[str] = ()) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = n = int(num_envs)
        self.config = cfg = config or TaskConfig()
        self.provider = scenes if isinstance(scenes, SceneProvider) else SceneProvider(scenes)
        self._episodes = list(episodes) if episodes is not None and cfg.mode == "eval" else None
        self._next_episode = 0
        if self._episodes is not None:
            self.train_scenes = []
            names = [e.scene for e in self._episodes]
            if not names:
                raise ValueError("the evaluation episode list is empty")
        else:
            self.train_scenes = self.provider.select(train_scenes)
            names = self.train_scenes
        self.bank = SceneBank(self.provider, names)
        self._embeddings = embedding_table(embeddings) if embeddings is not None else None
        self.zero_shot: ZeroShotView | None = None  # set_zero_shot(): a zero-shot model's view of its target
        dim = None if self._embeddings is None else self._embeddings.shape[1]
        self._embedding_dim = dim
        self._started = False  # reset() fixes the observation's form and keys
        self.cells = self._checked_cells(self.bank.gives_cells if cells is None else cells)  # None: where possible
        self.added = AddedSensors(sensors, n)
        self._make_observation_spaces()
        self.single_action_space = action_space()
        self.action_space = batch_space(self.single_action_space, n)
        self.memory = AgentMemory(n, cfg.resolved_memory)
        self.training_episodes = 0
        self.render_mode = None

        length = cfg.longest_episode
        self.state = np.zeros(n, np.int64)  # global state
        self.start = np.zeros(n, np.int64)
        self.target = np.zeros(n, np.int64)
        self.scene = np.zeros(n, np.int64)  # position in the bank
        self.t = np.zeros(n, np.int64)
        self.max_steps = np.ones(n, np.int64)
        self.first_seen = np.full(n, NEVER, np.int64)
        self.reward_sum = np.zeros(n, np.float64)
        self.wall = np.zeros(n, np.float64)
        self.meta = np.zeros(n, bool)
        self.active = np.zeros(n, bool)
        self.origin = np.zeros((n, 4), np.float32)
        self._uid = np.zeros(n, np.int64)
        self._next_uid = 1
        self._visited = np.zeros((n, self.bank.max_states), np.int64)  # == _uid[i]: visited in this episode
        self._actions = np.zeros((n, length), np.int8)
        self._collided = np.zeros((n, length), bool)
        self._states = np.zeros((n, length + 1), np.int64)  # local states
        self._specs: list[EpisodeSpec | None] = [None] * n
        self._tick = 0.0

    @property
    def image_table(self) -> np.ndarray:
        """(R, 512) float32, read-only: the cell features ``image_cells`` index (``cells=True`` only)."""
        if not self.cells:
            raise AttributeError("image_table exists with cells=True only (this env gives dense 'image' maps)")
        return self.bank.cell_table

    def give_cells(self, cells: bool) -> None:
        """Switch the observation between ``image`` and ``image_cells`` (before the first reset only)."""
        if bool(cells) == self.cells:
            return
        if self._started:
            raise RuntimeError("give_cells() after reset(): the form of the maps is fixed once episodes run")
        self.cells = self._checked_cells(cells)
        self._make_observation_spaces()

    def give_sensors(self, names: Sequence[str]) -> None:
        """Add the added sensors ``names`` (:mod:`mtnav.contracts.sensors`) to the observation (before the first
        reset only), as a model that reads them needs."""
        if tuple(names) == self.added.names:
            return
        if self._started:
            raise RuntimeError("give_sensors() after reset(): the observation's keys are fixed once episodes run")
        self.added = AddedSensors(names, self.num_envs)
        self._make_observation_spaces()

    def _checked_cells(self, cells: bool) -> bool:
        if cells and not self.bank.gives_cells:
            raise ValueError("cells=True needs compact scenes that share one table set (the mtnav default store); "
                             "these scenes' maps are stored dense: use cells=False")
        return bool(cells)

    def _make_observation_spaces(self) -> None:
        rows = len(self.bank.cell_table) if self.cells else None
        self.single_observation_space = observation_space(self.config.resolved_memory, self._embedding_dim,
                                                          cell_rows=rows, sensors=self.added.names)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def current_image(self, cells: bool) -> np.ndarray:
        """The maps (or with ``cells`` their cells) of the states the envs are in now, as the last observation
        gave them: what a checkpoint written in the other form resumes from."""
        mine, self.cells = self.cells, bool(cells)
        try:
            return self._expand(self.state, self.active)[0]
        finally:
            self.cells = mine

    @property
    def episode_list(self) -> list[EpisodeSpec]:
        """The evaluation episodes this env runs in order (empty when it draws training episodes)."""
        return list(self._episodes or [])

    @property
    def current_episodes(self) -> list[EpisodeSpec | None]:
        """The episode each env is running (None for an inactive env)."""
        return list(self._specs)

    # ---------------------------------------------------------------- episodes
    def _draw(self, k: int, options: dict[str, Any]) -> list[EpisodeSpec | None]:
        given = options.get("episodes")
        if given is not None:
            given = list(given)
            if len(given) != k:
                raise ValueError(f"reset option episodes: want {k} EpisodeSpec, got {len(given)}")
            return given
        if self._episodes is not None:
            out: list[EpisodeSpec | None] = self._episodes[self._next_episode:self._next_episode + k]
            self._next_episode += len(out)
            return out + [None] * (k - len(out))
        return [sample_training_episode(self.np_random, self.provider, self.train_scenes, self.config.goals) for _ in range(k)]

    def _begin(self, rows: np.ndarray, specs: list[EpisodeSpec | None]) -> None:
        """Start episodes in ``rows`` (None: the env becomes inactive)."""
        cfg = self.config
        live = []
        for i, spec in zip(rows.tolist(), specs):
            self._specs[i] = spec
            if spec is None:
                self.active[i] = False
                continue
            if spec.scene not in self.bank.position:
                raise ValueError(f"episode {spec.episode_id or spec}: scene {spec.scene!r} is not among this vector "
                                 "env's scenes")
            k = self.bank.position[spec.scene]
            scene = self.bank.scenes[k]
            check_episode(scene, spec)
            self.scene[i], self.target[i] = k, spec.target
            self.state[i] = self.start[i] = self.bank.offsets[k] + spec.start
            self.max_steps[i] = cfg.max_steps(scene.room_type)
            if cfg.mode == "train":
                self.meta[i] = cfg.rewards.meta_ability_active(self.training_episodes)
                self.training_episodes += 1
            else:
                self.meta[i] = False
            self._uid[i], self._next_uid = self._next_uid, self._next_uid + 1
            self._visited[i, spec.start] = self._uid[i]
            self._states[i, 0] = spec.start
            self.active[i] = True
            live.append(i)
        rows = np.array(live, np.int64)
        self.added.begin(rows)
        self.t[rows] = 0
        self.first_seen[rows] = NEVER
        self.reward_sum[rows] = 0.0
        self.wall[rows] = 0.0
        self.origin[rows] = 0.0
        self.origin[rows, :2] = self.bank.poses[self.state[rows], :2]

    # ---------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            first = np.atleast_1d(np.asarray(seed, dtype=object))[0]
            seed = check_seed(first, "reset(seed=...)", ENV_SEED_LIMIT)
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"episodes", "training_episode"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {', '.join(unknown)}: choose from episodes, training_episode")
        if "training_episode" in options:
            self.training_episodes = int(options["training_episode"])
        if self._episodes is not None:
            self._next_episode = 0
        rows = np.arange(self.num_envs)
        self._begin(rows, self._draw(self.num_envs, options))
        if not self.active.any():
            raise RuntimeError("no episode to run")
        obs = self._blank_inactive(self._observe(self.state, np.ones(self.num_envs, bool), reset_rows=rows))
        self._started = True
        self._tick = time.perf_counter()
        return obs, self._step_info(np.zeros(self.num_envs, bool), np.zeros(self.num_envs, bool))

    def step(self, actions: Any):
        if not self._started:
            raise RuntimeError("step() before reset()")
        if not self.active.any():
            raise RuntimeError("all evaluation episodes have finished: call reset() to run the list again")
        a = check_actions(actions, self.active)
        act = self.active.copy()
        s = self.state
        ns, failed, done_ok = transition(self.bank.succ, self.bank.class_visible, s, a, self.target)
        ns = np.where(act, ns, s)  # an inactive env stays put
        is_done = (a == DONE) & act
        collided = failed & act
        success = done_ok & act
        local = ns - self.bank.offsets[self.scene]
        rows = np.arange(self.num_envs)
        was_visited = self._visited[rows, local] == self._uid
        self._visited[rows[act], local[act]] = self._uid[act]
        col = np.minimum(self.t, self._actions.shape[1] - 1)
        self._actions[rows[act], col[act]] = a[act]
        self._collided[rows[act], col[act]] = collided[act]
        self.t[act] += 1
        self.added.acted(act, a[act])
        self._states[rows[act], self.t[act]] = local[act]
        self.state = ns

        image, objects = self._expand(ns, act)
        conf, box, truth = self._target_detection(objects, self.target)
        located = self.first_seen != NEVER
        d1 = self.bank.dist[self.target, ns].astype(np.int64)
        out = outcome(self.config, self.meta, a, collided, success, was_visited, conf,
                      self.bank.class_visible[ns, self.target], located,
                      self.bank.dist[self.target, s].astype(np.int64), d1, self.t, self.max_steps,
                      None if self.zero_shot is None else truth)
        newly = act & ~located & out.seen
        self.first_seen[newly] = self.t[newly]
        reward = np.where(act, out.reward, 0.0).astype(np.float64)
        self.reward_sum += reward
        pose = self.bank.poses[ns] - self.origin
        self.memory.observe(act, pose[act], box[act], conf[act], out.bump[act])

        terminated = is_done
        truncated = act & out.truncated
        ended = terminated | truncated
        now = time.perf_counter()
        self.wall[act] += (now - self._tick) / max(int(act.sum()), 1)
        obs = self._assemble(image, objects, pose, ~collided)
        info = self._step_info(collided, success)
        info["distance"] = d1
        if ended.any():
            done_rows = np.flatnonzero(ended)
            info["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for i in done_rows.tolist():
                info["final_obs"][i] = {k: v[i].copy(order="K") for k, v in obs.items()}  # K: no transpose
            info["_final_obs"] = ended.copy()
            self._episode_info(info, done_rows, success)
            self._begin(done_rows, self._draw(len(done_rows), {}))
            fresh = self._observe(self.state[done_rows], np.ones(len(done_rows), bool), reset_rows=done_rows)
            for k, v in fresh.items():
                obs[k][done_rows] = v
        obs = self._blank_inactive(obs)
        info["active"] = self.active.copy()  # after the autoresets: which envs the next step runs
        self._tick = now  # the rest of this step's work counts towards the next interval
        return obs, reward, terminated, truncated, info

    # ---------------------------------------------------------------- pieces
    def set_zero_shot(self, view: ZeroShotView | None) -> None:
        """Show the agent its targets as a zero-shot model sees them (:mod:`mtnav.env.zeroshot`); None: as MT."""
        self.zero_shot = view

    def _target_detection(self, objects: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                  np.ndarray]:
        """(confidence, box) of the target's detection as the agent's memory and reward read it, and the ground
        truth's confidence (the target's own row, for the metrics). A zero-shot view rewrites ``objects``."""
        at = np.arange(len(target))
        truth = objects[at, target, CONFIDENCE_COLUMN].copy()
        if self.zero_shot is None:
            return truth, objects[at, target, BOX_COLUMNS], truth
        conf, box = self.zero_shot.apply(objects, target)
        return conf, box, truth

    def _expand(self, states: np.ndarray, live: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image (or its cells) and object observations (target column still 0) of ``states``; blank where not
        ``live``."""
        b = len(states)
        objects = np.empty((b,) + OBJECTS_SHAPE, np.float32)
        objects[:, :, TARGET_INDICATOR_COLUMN] = 0.0
        if live.all():
            image, _ = self.bank.features(states, objects[:, :, :TARGET_INDICATOR_COLUMN], cells=self.cells)
            return image, objects
        objects[~live] = 0.0
        idx = np.flatnonzero(live)
        if self.cells:
            image = np.full((b, N_CELLS), self.bank.blank_cell, np.int64)
            if len(idx):
                image[idx], objects[idx, :, :TARGET_INDICATOR_COLUMN] = self.bank.features(states[idx], cells=True)
            return image, objects
        if not len(idx):
            return np.zeros((b,) + RESNET_SHAPE, np.float32), objects
        maps, objects[idx, :, :TARGET_INDICATOR_COLUMN] = self.bank.features(states[idx])
        image = empty_maps_like(maps, b)
        image[~live] = 0.0
        image[idx] = maps
        return image, objects

    def _observe(self, states: np.ndarray, last_ok: np.ndarray, reset_rows: np.ndarray) -> dict[str, np.ndarray]:
        """Observations of freshly (re)started envs ``reset_rows``; starts their memories."""
        live = self.active[reset_rows]
        image, objects = self._expand(states, live)
        tgt = self.target[reset_rows]
        conf, box, truth = self._target_detection(objects, tgt)
        pose = self.bank.poses[states] - self.origin[reset_rows]
        lr = reset_rows[live]
        self.memory.reset(lr, pose[live], box[live], conf[live])
        seen = seen_at_start(self.config, truth, self.bank.class_visible[states, tgt])
        self.first_seen[lr[seen[live]]] = 0
        return self._assemble(image, objects, pose, last_ok, reset_rows)

    def _assemble(self, image: np.ndarray, objects: np.ndarray, pose: np.ndarray, last_ok: np.ndarray,
                  rows: np.ndarray | slice = slice(None)) -> dict[str, np.ndarray]:
        tgt = self.target[rows]
        if self.zero_shot is None:  # a zero-shot model's indicator column holds similarities (_target_detection)
            objects[np.arange(len(tgt)), tgt, TARGET_INDICATOR_COLUMN] = 1.0
        obs = {"image_cells" if self.cells else "image": image, "objects": objects, "target": tgt.copy(),
               "pose": pose.astype(np.float32), "last_action_success": last_ok.astype(np.float32)[:, None]}
        obs.update(self.memory.arrays(rows))
        if self._embeddings is not None:
            obs["target_embedding"] = self._embeddings[tgt]
        obs.update(self.added.observe(rows, last_ok, obs["pose"], self.t))
        return obs

    def _blank_inactive(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        idle = ~self.active
        if idle.any():
            for k, v in obs.items():
                v[idle] = self.bank.blank_cell if k == "image_cells" else 0
        return obs

    def optimal_actions(self) -> np.ndarray:
        """The oracle's actions (privileged; for baselines only); 0 for inactive envs."""
        out = np.zeros(self.num_envs, np.int64)
        act = self.active
        if act.any():
            out[act] = optimal_moves(self.bank.succ, self.bank.dist, self.state[act], self.target[act])
        return out

    # ---------------------------------------------------------------- R_MA
    def set_meta_ability_episodes(self, episodes: int | None) -> None:
        """Close (or move) the R_MA window: training episodes from ``episodes`` on earn R_B only. The trainer calls
        it when a window left to the run's length closes (:class:`~mtnav.train.envs.RmaWindow`)."""
        rewards = dataclasses.replace(self.config.rewards, meta_ability_episodes=episodes)
        self.config = dataclasses.replace(self.config, rewards=rewards)

    def close_extras(self, **kwargs: Any) -> None:
        self._started = False
