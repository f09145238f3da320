"""The task's step protocol: what a step decides besides the next state and the observation.

:func:`~mtnav.env.transition.transition` moves the agent; :func:`outcome` then says, from the state it reached and
what the agent detects there, whether the action was a collision, whether the target now counts as seen, what the
reward is and whether the episode is cut off; :func:`episode_record` is what an ended episode is scored from. The
single env and the vector env both step through these functions (as through ``transition``), so the rules live
once. Inputs may be Python scalars (the single env's hot path: the arithmetic then stays in Python, about five
times cheaper than on numpy scalars) or numpy arrays of a common shape (the vector env); outputs follow.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import numpy as np

from mtnav.config.task import TaskConfig
from mtnav.constants import DONE, MOVE_AHEAD, TARGET_CLASSES
from mtnav.env.metrics import NEVER, EpisodeRecord
from mtnav.env.rewards import total_reward
from mtnav.env.scenes import TaskScene


class Outcome(NamedTuple):
    """What one step decided (scalars or arrays alike)."""

    hit: Any  # a collision with an obstacle (CP, R_o), by the task's ``collisions`` rule
    bump: Any  # a MoveAhead that failed: the obstacle memory records the cell ahead
    revisit: Any  # a move that did not fail, into a state already visited in this episode (R_e, REP)
    detected: Any  # the target's detection at s_{t+1} is above the seen threshold
    seen: Any  # detected, or the target visible from s_{t+1}: the "navigate to" phase begins here
    reward: Any  # R_B, plus R_MA where ``meta``
    truncated: Any  # not a Done, and the episode has taken its last step


def outcome(cfg: TaskConfig, meta: Any, action: Any, collided: Any, success: Any, was_visited: Any, conf: Any,
            visible: Any, located: Any, dist_before: Any, dist_after: Any, steps: Any, max_steps: Any,
            truth: Any = None) -> Outcome:
    """The step's :class:`Outcome`. ``collided``/``success``: :func:`~mtnav.env.transition.transition`'s
    ``failed``/``success``; ``was_visited``: s_{t+1} was visited before this step; ``conf``: the target's
    detection confidence at s_{t+1}; ``visible``: an instance of it is visible from s_{t+1}; ``located``: seen at or
    before s_t; ``dist_*``: shortest-path steps to it from s_t and s_{t+1}; ``steps``: the episode's steps with this
    one; ``truth``: the target's own detection where ``conf`` is a zero-shot model's signal (the "navigate to"
    phase a metric reads begins on the ground truth, default ``conf``)."""
    is_move = action != DONE
    revisit = is_move & (collided == 0) & was_visited
    hit = cfg.obstacle_hits(action, collided)
    detected = conf > _as_float32(cfg.seen_threshold)
    reward = total_reward(cfg.rewards, meta, action, hit, success, revisit, detected, visible, located,
                          dist_before, dist_after)
    seen = (detected if truth is None else truth > _as_float32(cfg.seen_threshold)) | visible
    return Outcome(hit, collided & (action == MOVE_AHEAD), revisit, detected, seen, reward,
                   is_move & (steps >= max_steps))


def seen_at_start(cfg: TaskConfig, conf: Any, visible: Any) -> Any:
    """Whether an episode's first state already counts as having seen the target (its first frame is then 0)."""
    return (conf > _as_float32(cfg.seen_threshold)) | visible


@functools.lru_cache(maxsize=16)
def _as_float32(threshold: float) -> float:
    """The threshold as float32 holds it, as a Python float: a float32 confidence then compares alike whether it
    comes as a Python float (cheap arithmetic) or in a float32 array (which rounds the threshold so)."""
    return float(np.float32(threshold))


def episode_record(scene: TaskScene, target: int, start: int, actions: np.ndarray, states: np.ndarray,
                   collided: np.ndarray, success: bool, first_seen: int, reward: float, wall_time: float,
                   episode_id: str | None) -> EpisodeRecord:
    """The record an ended episode is scored from (``states`` local to ``scene``, the start first)."""
    dist = scene.dist[target]
    return EpisodeRecord(
        scene=scene.name, room_type=scene.room_type, target=TARGET_CLASSES[target], actions=actions, states=states,
        collided=collided, success=success, best_length=int(dist[start]), first_seen=first_seen,
        nav_best_length=int(dist[states[first_seen]]) if first_seen != NEVER else NEVER, reward=reward,
        wall_time=wall_time, episode_id=episode_id)
