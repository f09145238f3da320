"""The navigation task: Gymnasium env and vector env, agent-side memories, rewards and metrics.

Public API::

    ObjectNavEnv, VectorObjectNavEnv        # the task, one agent or a batch (task.py, vector.py)
    TaskConfig, RewardConfig, MemoryConfig  # options (config.py, rewards.py, memory.py)
    EpisodeSpec                             # scene, start state, target class (episodes.py)
    AgentMemory                             # TOMG, pose history, obstacle cells, batched (memory.py)
    EpisodeRecord, episode_metrics          # per-episode SR, SPL, SSR, NSNPL, REP, CP (metrics.py)
    aggregate, summarize                    # ALL / L>=5 and per target, scene, room type (aggregate.py)

The Gymnasium id ``mtnav/ObjectNav-v0`` is registered by importing :mod:`mtnav.gym` (a layer above: it evaluates).
"""

from mtnav.env.aggregate import aggregate, summarize
from mtnav.config.task import TaskConfig
from mtnav.env.episodes import EpisodeSpec
from mtnav.env.memory import AgentMemory
from mtnav.config.task import MemoryConfig
from mtnav.env.metrics import EpisodeRecord, episode_metrics
from mtnav.config.task import RewardConfig
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv


__all__ = ["ObjectNavEnv", "VectorObjectNavEnv", "TaskConfig", "RewardConfig", "MemoryConfig", "EpisodeSpec",
           "AgentMemory", "EpisodeRecord", "episode_metrics", "aggregate", "summarize"]
