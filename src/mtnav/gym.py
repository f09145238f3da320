"""Gymnasium registration: ``gymnasium.make("mtnav/ObjectNav-v0", data=..., split=...)`` and ``make_vec``.

Importing this module registers the id (``gymnasium.make("mtnav.gym:mtnav/ObjectNav-v0", ...)`` imports it
for you). ``split="train"`` draws training episodes from the dataset's training scenes; ``"val"`` / ``"test"``
runs the dataset's episode lists in order (evaluation mode: 100 steps, 200 in living rooms), skipping, and
counting in ``env.unwrapped.episode_account``, the entries that cannot be run faithfully. ``task`` is a
:class:`~mtnav.config.task.TaskConfig` (or its dict) for other rules; ``episodes`` keeps the first N of each
room type's list.
"""

from __future__ import annotations

from mtnav.errors import OptionError

from dataclasses import replace
from pathlib import Path
from typing import Any

ENV_ID = "mtnav/ObjectNav-v0"
SPLITS = ("train", "val", "test")


def _setup(data: str | Path, split: str, task: Any, episodes: int | None):
    from mtnav.config.task import TaskConfig
    from mtnav.env.scenes import SceneProvider
    from mtnav.offline.reader import OfflineDataset

    if split not in SPLITS:
        raise OptionError(f"{ENV_ID}: split must be one of {', '.join(SPLITS)}, got {split!r}")
    dataset = OfflineDataset(data)
    provider = SceneProvider(dataset)
    cfg = task if isinstance(task, TaskConfig) else TaskConfig.from_dict(dict(task or {}))
    if split == "train":
        return provider, replace(cfg, mode="train"), dataset.split_scenes("train"), None, {}
    from mtnav.evaluation.runner import load_eval_episodes

    specs, account = load_eval_episodes(dataset, provider, split, episodes)
    return provider, replace(cfg, mode="eval"), None, specs, account


def make_env(data: str | Path, split: str = "train", task: Any = None, episodes: int | None = None,
             embeddings: Any = None, **kwargs: Any):
    """One :class:`~mtnav.env.task.ObjectNavEnv` (Gymnasium's entry point)."""
    from mtnav.env.task import ObjectNavEnv

    provider, cfg, scenes, specs, account = _setup(data, split, task, episodes)
    env = ObjectNavEnv(provider, config=cfg, train_scenes=scenes, episodes=specs, embeddings=embeddings, **kwargs)
    env.episode_account = account
    return env


def make_vec_env(num_envs: int, data: str | Path, split: str = "train", task: Any = None,
                 episodes: int | None = None, embeddings: Any = None, **kwargs: Any):
    """A :class:`~mtnav.env.vector.VectorObjectNavEnv` of ``num_envs`` (Gymnasium's vector entry point)."""
    from mtnav.env.vector import VectorObjectNavEnv

    provider, cfg, scenes, specs, account = _setup(data, split, task, episodes)
    env = VectorObjectNavEnv(provider, num_envs, config=cfg, train_scenes=scenes, episodes=specs,
                             embeddings=embeddings, **kwargs)
    env.episode_account = account
    return env


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="mtnav.gym:make_env", vector_entry_point="mtnav.gym:make_vec_env",
                           disable_env_checker=True)  # check_env passes; the passive checker would copy every obs


register()
