"""What the vector env keeps of its episodes: their records and metrics when they end, and the whole state of the
episodes in flight for a checkpoint (:meth:`EpisodeBook.state_dict`), apart from the stepping itself."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mtnav.contracts import EPISODE_FLOATS
from mtnav.contracts.plugins import episode_metrics as plugin_metrics
from mtnav.env.episodes import EpisodeSpec
from mtnav.env.metrics import NEVER, EpisodeRecord, episode_metrics
from mtnav.env.protocol import episode_record


class EpisodeBook:
    """The bookkeeping half of :class:`~mtnav.env.vector.VectorObjectNavEnv` (its arrays are the env's own)."""

    def _step_info(self, collided: np.ndarray, success: np.ndarray) -> dict[str, Any]:
        """Privileged per-step facts (metrics, logging); never part of the observation."""
        return {"active": self.active.copy(), "collided": collided.copy(), "success": success.copy(),
                "seen": self.first_seen != NEVER, "scene_index": self.scene.copy()}

    def _episode_info(self, info: dict[str, Any], rows: np.ndarray, success: np.ndarray) -> None:
        n = self.num_envs
        ep: dict[str, np.ndarray] = {"r": np.zeros(n), "l": np.zeros(n, np.int64), "t": np.zeros(n)}
        keys = (*EPISODE_FLOATS, *(m.name for m in plugin_metrics()))  # plug-in thinkings' metrics too
        for k in keys:
            ep.setdefault(k, np.full(n, np.nan))
        metrics = np.full(n, None, dtype=object)
        for i in rows.tolist():
            m = episode_metrics(self.record(i, bool(success[i])), self.config.collisions)
            metrics[i] = m
            ep["r"][i], ep["l"][i], ep["t"][i] = m["reward"], m["ep_length"], m["episode_time"]
            for k in keys:
                ep[k][i] = np.nan if m[k] is None else m[k]
        mask = np.zeros(n, bool)
        mask[rows] = True
        info["episode_metrics"], info["_episode_metrics"] = ep, mask
        info["episode_records"], info["_episode_records"] = metrics, mask.copy()

    def record(self, i: int, success: bool) -> EpisodeRecord:
        """The record of env ``i``'s current episode (scored when it ends)."""
        spec, n = self._specs[i], int(self.t[i])
        return episode_record(self.bank.scenes[int(self.scene[i])], int(self.target[i]), spec.start,
                              self._actions[i, :n].copy(), self._states[i, :n + 1].copy(),
                              self._collided[i, :n].copy(), success, int(self.first_seen[i]),
                              float(self.reward_sum[i]), float(self.wall[i]), spec.episode_id)

    # checkpoints
    _ARRAYS = ("state", "start", "target", "scene", "t", "max_steps", "first_seen", "reward_sum", "wall", "meta",
               "active", "origin", "_uid", "_visited", "_actions", "_collided", "_states")
    _MEMORY = ("tomg", "tomg_count", "history", "history_count", "obstacles", "obstacle_count")


    def state_dict(self) -> dict[str, Any]:
        """The episodes in flight as numpy arrays and plain values: with the same dataset and config,
        :meth:`load_state_dict` continues them exactly (the generator included)."""
        return {
            "arrays": {k: getattr(self, k).copy() for k in self._ARRAYS},
            "memory": {k: getattr(self.memory, k).copy() for k in self._MEMORY},
            "episodes": [None if e is None else [e.scene, e.start, e.target, e.episode_id] for e in self._specs],
            "counters": {"training_episodes": int(self.training_episodes), "next_uid": int(self._next_uid),
                         "next_episode": int(self._next_episode), "started": bool(self._started)},
            "rng": self.np_random.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s episodes; an array of another shape (other ``num_envs``, dataset or memory
        sizes) is an error naming it, and nothing is changed then."""
        try:
            arrays, memory = state["arrays"], state["memory"]
            episodes, counters, rng = state["episodes"], state["counters"], state["rng"]
        except (KeyError, TypeError):
            raise ValueError("vector env state: want the keys arrays, memory, episodes, counters and rng") from None
        staged = []
        for owner, names, given in ((self, self._ARRAYS, arrays), (self.memory, self._MEMORY, memory)):
            for k in names:
                current, value = getattr(owner, k), np.asarray(given[k])
                if value.shape != current.shape:
                    raise ValueError(f"vector env state {k!r} has shape {value.shape}, this env has {current.shape} "
                                     "(another num_envs, dataset or memory size?)")
                staged.append((owner, k, value.astype(current.dtype, copy=True)))
        if len(episodes) != self.num_envs:
            raise ValueError(f"vector env state holds {len(episodes)} episodes, this env runs {self.num_envs}")
        for owner, k, value in staged:
            setattr(owner, k, value)
        self._specs = [None if e is None else EpisodeSpec(e[0], int(e[1]), int(e[2]), e[3]) for e in episodes]
        self.training_episodes = int(counters["training_episodes"])
        self._next_uid, self._next_episode = int(counters["next_uid"]), int(counters["next_episode"])
        self._started = bool(counters["started"])
        self.np_random.bit_generator.state = rng
        self._tick = time.perf_counter()
