"""The agent's own memories, batched over N agents as fixed-capacity arrays plus counts.

They hold only what the agent could record itself (its pose relative to the episode start, its detections, its
failed moves), so they may be run by the environment (and put in the observation) or by the agent. Fixed shapes
keep a batch free of Python loops and fit every vector-env and RL library. Rows ``[0:count]`` are valid, oldest
first; the rest are zeros.

- TOMG (target-oriented memory graph, the navigation thinking's input): a node — target box/300 (4), confidence
  (1), x, z, rotation, horizon (4) — whenever the target's detection confidence exceeds the threshold (0.4).
- History (exploration): the pose at every step, the current one included.
- Obstacles (obstacle thinking): the cell one step ahead of every failed MoveAhead, each cell once.
"""

from __future__ import annotations


import numpy as np

from mtnav.constants import GRID_SIZE, ROTATION_STEP
from mtnav.contracts import (
    CELL_WIDTH, POSE_WIDTH, TOMG_WIDTH,
)
from mtnav.config.task import MemoryConfig

_CELL_TOL = GRID_SIZE / 10  # two obstacle cells closer than this are the same cell

# (dx, dz) of MoveAhead per rotation index (0, 45, ..., 315): 0 = +z, 90 = +x, diagonals move both.
_AHEAD = GRID_SIZE * np.array([[0, 1], [1, 1], [1, 0], [1, -1], [0, -1], [-1, -1], [-1, 0], [-1, 1]], np.float32)


def cell_ahead(pose: np.ndarray) -> np.ndarray:
    """(x, z) one MoveAhead in front of each pose (x, z, rotation deg, horizon): where a failed move bumped."""
    pose = np.asarray(pose, dtype=np.float32)
    rot_index = np.round(pose[..., 2] / ROTATION_STEP).astype(np.int64) % len(_AHEAD)
    return pose[..., :2] + _AHEAD[rot_index]


def _push(buf: np.ndarray, count: np.ndarray, rows: np.ndarray, values: np.ndarray) -> None:
    """Append one row to each buffer ``rows`` of a FIFO batch, dropping the oldest row where it is full."""
    if rows.size == 0:
        return
    cap = buf.shape[1]
    full = rows[count[rows] >= cap]
    if full.size:
        buf[full, :-1] = buf[full, 1:]
    buf[rows, np.minimum(count[rows], cap - 1)] = values
    count[rows] = np.minimum(count[rows] + 1, cap)


class AgentMemory:
    """TOMG, pose history and obstacle memories of ``num_envs`` agents.

    Call :meth:`reset` at the start of an episode and :meth:`observe` after every step, with poses relative to
    the episode start and the target's row of the detections (box/300, confidence).
    """

    def __init__(self, num_envs: int, config: MemoryConfig | None = None) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.config = cfg = config or MemoryConfig()
        self.num_envs = num_envs
        self.tomg = np.zeros((num_envs, cfg.tomg_capacity, TOMG_WIDTH), np.float32)
        self.tomg_count = np.zeros(num_envs, np.int64)
        self.history = np.zeros((num_envs, cfg.history_rows, POSE_WIDTH), np.float32)
        self.history_count = np.zeros(num_envs, np.int64)
        self.obstacles = np.zeros((num_envs, cfg.obstacle_capacity, CELL_WIDTH), np.float32)
        self.obstacle_count = np.zeros(num_envs, np.int64)
        self._threshold32 = np.float32(cfg.tomg_threshold)

    def _rows(self, envs: np.ndarray | None) -> np.ndarray:
        if envs is None:
            return np.arange(self.num_envs)
        envs = np.asarray(envs)
        return np.flatnonzero(envs) if envs.dtype == bool else envs.astype(np.int64).reshape(-1)

    def reset(self, envs: np.ndarray | None, pose: np.ndarray, target_box: np.ndarray,
              target_conf: np.ndarray) -> None:
        """Empty the memories of ``envs`` (indices or a mask; None = all) and record their first observation."""
        rows = self._rows(envs)
        for buf, count in self._buffers():
            buf[rows] = 0
            count[rows] = 0
        self._record(rows, pose, target_box, target_conf, None)

    def observe(self, envs: np.ndarray | None, pose: np.ndarray, target_box: np.ndarray, target_conf: np.ndarray,
                failed_move_ahead: np.ndarray) -> None:
        """Record one step of ``envs``: the new pose, the target's detection, and whether MoveAhead failed.

        ``failed_move_ahead[i]`` means the step's MoveAhead collided, so the cell ahead of ``pose[i]`` (the pose
        did not change) is an obstacle.
        """
        self._record(self._rows(envs), pose, target_box, target_conf, failed_move_ahead)

    def _record(self, rows: np.ndarray, pose, target_box, target_conf, failed) -> None:
        pose = np.asarray(pose, np.float32).reshape(len(rows), POSE_WIDTH)
        if failed is not None:
            failed = np.asarray(failed, bool).reshape(len(rows))
            if failed.any():
                self._add_obstacles(rows[failed], cell_ahead(pose[failed]))
        _push(self.history, self.history_count, rows, pose)
        conf = np.asarray(target_conf, np.float32).reshape(len(rows))
        seen = conf > self.config.tomg_threshold
        if seen.any():
            box = np.asarray(target_box, np.float32).reshape(len(rows), 4)
            node = np.concatenate([box[seen], conf[seen, None], pose[seen]], axis=1)
            _push(self.tomg, self.tomg_count, rows[seen], node)

    def reset_one(self, env: int, pose: np.ndarray, target_box: np.ndarray, target_conf: float) -> None:
        """:meth:`reset` for one agent (the single env's path; same result)."""
        for buf, count in self._buffers():
            buf[env] = 0
            count[env] = 0
        self.observe_one(env, pose, target_box, target_conf, False)

    def observe_one(self, env: int, pose: np.ndarray, target_box: np.ndarray, target_conf: float,
                    failed_move_ahead: bool) -> None:
        """:meth:`observe` for one agent, without the batch machinery: the single env's hot path (same result)."""
        if failed_move_ahead:
            cell = pose[:2] + _AHEAD[int(round(float(pose[2]) / ROTATION_STEP)) % len(_AHEAD)]
            n = int(self.obstacle_count[env])
            if self.config.obstacle_repeats or n == 0 or \
                    not (np.abs(self.obstacles[env, :n] - cell) < _CELL_TOL).all(axis=1).any():
                self._push_one(self.obstacles, self.obstacle_count, env, cell)
        self._push_one(self.history, self.history_count, env, pose)
        if np.float32(target_conf) > self._threshold32:  # in float32, as the batch compares
            row = self._push_one(self.tomg, self.tomg_count, env, None)
            row[:4] = target_box
            row[4] = target_conf
            row[5:] = pose

    @staticmethod
    def _push_one(buf: np.ndarray, count: np.ndarray, env: int, values) -> np.ndarray:
        n = int(count[env])
        cap = buf.shape[1]
        if n >= cap:
            buf[env, :-1] = buf[env, 1:]
            n = cap - 1
        else:
            count[env] = n + 1
        row = buf[env, n]
        if values is not None:
            row[:] = values
        return row

    def _add_obstacles(self, rows: np.ndarray, cells: np.ndarray) -> None:
        if self.config.obstacle_repeats:  # every bump is a node, as the release's obstacle graph appends one
            _push(self.obstacles, self.obstacle_count, rows, cells)
            return
        cap = self.config.obstacle_capacity
        valid = np.arange(cap)[None, :] < self.obstacle_count[rows, None]
        same = np.all(np.abs(self.obstacles[rows] - cells[:, None, :]) < _CELL_TOL, axis=2) & valid
        new = ~same.any(axis=1)
        _push(self.obstacles, self.obstacle_count, rows[new], cells[new])

    def _buffers(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        return ((self.tomg, self.tomg_count), (self.history, self.history_count),
                (self.obstacles, self.obstacle_count))

    def arrays(self, envs: np.ndarray | slice | int = slice(None)) -> dict[str, np.ndarray]:
        """Copies of the memories of ``envs`` under the observation's keys (an int gives one env's, unbatched,
        with ``np.int64`` counts)."""
        if type(envs) is int:  # the single env's step: six plain lookups, no loop
            return {"tomg": self.tomg[envs].copy(), "tomg_count": self.tomg_count[envs],
                    "history": self.history[envs].copy(), "history_count": self.history_count[envs],
                    "obstacles": self.obstacles[envs].copy(), "obstacle_count": self.obstacle_count[envs]}
        out = {}
        for key, buf, count_key, count in (("tomg", self.tomg, "tomg_count", self.tomg_count),
                                           ("history", self.history, "history_count", self.history_count),
                                           ("obstacles", self.obstacles, "obstacle_count", self.obstacle_count)):
            out[key] = buf[envs].copy()
            n = count[envs]
            out[count_key] = n.copy() if isinstance(n, np.ndarray) else n
        return out
