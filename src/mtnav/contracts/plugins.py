"""What a thinking from another package adds beyond its encoder: a reward term, an episode metric, and discovery.

A sixth meta-ability comes with a reward that trains it and a metric that judges it, as the paper's four do.
Both are torch-free functions, registered here so the env (which pays rewards and scores episodes) never
imports the thinking:

- a :class:`RewardTerm` reads one transition (:class:`Transition`: Python scalars in the single env, numpy arrays
  in the vector env, so the function must use only arithmetic and comparisons, as :mod:`mtnav.env.rewards` does)
  and returns what the term pays per unit of its weight; it is paid, as the paper's R_MA, only inside the R_MA
  window and only to a model with that thinking;
- an :class:`EpisodeMetric` reads a finished episode's record and returns a number; the episode's metrics, the
  evaluation summary and its breakdowns then carry it under its name.

Packages announce their thinkings in the entry-point group ``mtnav.thinkings`` (``name = "module"``); the module
is imported, which registers its thinking, the first time a config names a thinking that is not known yet.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

ENTRY_POINT_GROUP = "mtnav.thinkings"
REWARD_TERMS: tuple[str, ...] = ("search", "navigation", "exploration", "obstacle")  # the env's own R_MA terms


@dataclass(frozen=True)
class Transition:
    """One step (s_t, a_t, s_{t+1}) as the reward sees it; the fields are scalars or arrays of one batch."""

    action: Any  # a_t
    hit: Any  # a_t collided with an obstacle (the task's `collisions` rule)
    success: Any  # a_t was a successful Done
    revisit: Any  # a_t moved into a state already visited in this episode
    detected: Any  # the target's detection at s_{t+1} is above the seen threshold
    visible: Any  # an instance of the target is visible from s_{t+1}
    located: Any  # the target was seen at or before s_t
    dist_before: Any  # shortest path to the target from s_t, in steps (-1: unreachable)
    dist_after: Any  # ... from s_{t+1}


@dataclass(frozen=True)
class RewardTerm:
    """A meta-ability reward: ``weight * pays(transition)`` per step, inside the R_MA window.

    ``weight_option``: a model option of the thinking that overrides ``weight`` (``key=value`` on the command
    line); None keeps ``weight``.
    """

    name: str
    weight: float
    pays: Callable[[Transition], Any]
    help: str = ""
    weight_option: str | None = None


@dataclass(frozen=True)
class EpisodeMetric:
    """A per-episode figure computed from the episode's :class:`~mtnav.env.metrics.EpisodeRecord`."""

    name: str
    compute: Callable[[Any], float]
    label: str = ""
    help: str = ""


_REWARDS: dict[str, RewardTerm] = {}
_METRICS: dict[str, EpisodeMetric] = {}
_loaded = False


def _register(table: dict, item: Any, what: str, reserved: tuple[str, ...]) -> Any:
    if not isinstance(item.name, str) or not item.name.isidentifier():
        raise ValueError(f"a {what} needs a name that is an identifier, got {item.name!r}")
    if item.name in reserved:
        raise ValueError(f"{what} {item.name!r} is one of mtnav's own; choose another name")
    known = table.get(item.name)
    if known is not None and known != item:
        raise ValueError(f"a {what} named {item.name!r} is already registered")
    table[item.name] = item
    return item


def register_reward_term(term: RewardTerm) -> RewardTerm:
    """Make ``term`` payable; a thinking names it as its ``reward_term``."""
    return _register(_REWARDS, term, "reward term", REWARD_TERMS)


def register_metric(metric: EpisodeMetric) -> EpisodeMetric:
    """Make ``metric`` part of every episode's figures and every summary."""
    from mtnav.contracts.metrics import EPISODE_FLOATS, MEAN_KEYS

    return _register(_METRICS, metric, "metric", (*EPISODE_FLOATS, *MEAN_KEYS, "count", "nav_count"))


def reward_term(name: str) -> RewardTerm:
    """The registered term ``name``; plug-ins are loaded first where they were not (an env worker process)."""
    if name not in _REWARDS:
        load_plugins()
    try:
        return _REWARDS[name]
    except KeyError:
        raise ValueError(f"unknown reward term {name!r}; registered: {', '.join(sorted(_REWARDS)) or 'none'}") from None


def episode_metrics() -> tuple[EpisodeMetric, ...]:
    """The metrics registered by plug-ins, in registration order (loading them once in a fresh process)."""
    load_plugins()
    return tuple(_METRICS.values())


def load_plugins() -> list[str]:
    """Import every module announced in the ``mtnav.thinkings`` entry-point group (once); returns their names.

    A module that fails to import is an error naming its entry point and package, not a silent omission.
    """
    global _loaded
    if _loaded:
        return []
    _loaded = True
    names = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as e:  # noqa: BLE001 - re-raised with the entry point named
            dist = getattr(ep.dist, "name", "?")
            raise ImportError(f"entry point {ep.name!r} ({ep.value}) of package {dist!r} in group "
                              f"{ENTRY_POINT_GROUP!r} failed to import: {type(e).__name__}: {e}") from e
        names.append(ep.name)
    return names


__all__ = ["ENTRY_POINT_GROUP", "REWARD_TERMS", "EpisodeMetric", "RewardTerm", "Transition", "episode_metrics", "load_plugins",
           "register_metric", "register_reward_term", "reward_term"]
