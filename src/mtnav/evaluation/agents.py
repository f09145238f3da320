"""What the eval runner drives: the ``Agent`` protocol and the two reference agents, random and oracle.

An agent sees a batch of observations (the vector env's dict, one row per environment) and returns one action per
row. ``reset(mask)`` tells it which rows have just started a new episode, so a recurrent agent can clear them.
The oracle is the one agent allowed privileged information: it asks the environment for the shortest-path move,
so it bounds what any agent can score (SR, SPL and NSNPL 100, CP and REP 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces

from mtnav.constants import NUM_ACTIONS


@dataclass(frozen=True)
class AgentContext:
    """What an agent may need to set itself up: the batch size, a seed, and the spaces of one environment."""

    num_envs: int
    seed: int
    observation_space: spaces.Dict
    action_space: spaces.Discrete
    env: Any = None  # the vector env; only the oracle reads it
    greedy: bool = True  # a checkpoint acts by argmax (the field's evaluation); False: actions sampled


@runtime_checkable
class Agent(Protocol):
    """A batched policy: ``act(obs_batch) -> actions (num_envs,) int``."""

    name: str

    def reset(self, mask: np.ndarray) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


class RandomAgent:
    """Uniform over the six actions, Done included: the paper's "Random" rows."""

    name = "random"

    def __init__(self, ctx: AgentContext) -> None:
        self._rng = np.random.default_rng(ctx.seed)
        self._n = ctx.num_envs

    def reset(self, mask: np.ndarray) -> None:
        """Stateless: nothing to clear."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self._rng.integers(0, NUM_ACTIONS, size=self._n)


class OracleAgent:
    """Follows shortest paths (privileged: reads the environment's distance tables) and stops when in view."""

    name = "oracle"

    def __init__(self, ctx: AgentContext) -> None:
        if ctx.env is None or not hasattr(ctx.env, "optimal_actions"):
            raise ValueError("the oracle agent needs the environment (one with optimal_actions())")
        self._env = ctx.env

    def reset(self, mask: np.ndarray) -> None:
        """Stateless: nothing to clear."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self._env.optimal_actions()


BUILTIN_AGENTS = {"random": RandomAgent, "oracle": OracleAgent}
