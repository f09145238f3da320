"""The environments a run trains and validates on, wired to its model.

The model decides the reward: ``ModelConfig.reward_terms()`` names the meta-ability terms its thinkings earn, the
others are set to 0 (removing a meta-ability removes its reward), and ``rma`` decides how long R_MA is paid
(``off`` -> 0 episodes, ``early`` -> the first ``rma_episodes``, ``all`` -> always; :class:`RmaWindow` says how a
window left to the run, ``rma_episodes=0``, scales with its length). The schedule's clock is the
global count of training episodes, which the trainers keep and hand to the env (``env.training_episodes``), so
it is one clock across environments, A3C workers and ranks.

MT-ZS trains only on seen goals with a detector blind to the unseen classes: :class:`SeenGoalsProvider` draws
training goals among ``seen_goals(split, room)`` and :func:`observation_tensors` blinds the ``objects`` rows.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mtnav.constants import CLASS_INDEX, NUM_CLASSES
from mtnav.contracts import REWARD_TERMS, reward_term, seen_goals
from mtnav.config.task import TaskConfig
from mtnav.config.train import TrainConfig
from mtnav.config.task import PAPER_META_ABILITY_EPISODES, PAPER_TRAINING_EPISODES, RewardConfig
from mtnav.env.scenes import SceneProvider, TaskScene
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.env.workers import WorkerVectorEnv
from mtnav.errors import DataError, MissingFileError
from mtnav.config.model import ModelConfig
from mtnav.models.zeroshot import zero_shot_view
from mtnav.offline.reader import OfflineDataset


# The paper pays R_MA in the first 0.2M of its 3M training episodes: a window left to the run is this share of it.
RMA_SHARE = PAPER_META_ABILITY_EPISODES / PAPER_TRAINING_EPISODES


@dataclass(frozen=True)
class RmaWindow:
    """The training episodes that earn R_MA in one run: the first ``episodes`` (None: all), or, for a run capped
    by steps whose window is left to its length, every episode started before step ``close_step``: the trainer
    then closes the window at the episodes started so far (:meth:`closed`), and a checkpoint keeps that count."""

    episodes: int | None
    close_step: int | None = None

    @property
    def open(self) -> bool:
        """Still waiting for ``close_step``."""
        return self.close_step is not None

    def closes_at(self, steps: int) -> bool:
        return self.close_step is not None and steps >= self.close_step

    def closed(self, started: int) -> RmaWindow:
        return RmaWindow(int(started))

    def active(self, started: int) -> bool:
        """Whether the next training episode (``started`` so far) earns R_MA."""
        return self.open or self.episodes is None or started < self.episodes


def rma_window(train: TrainConfig, model: ModelConfig) -> RmaWindow:
    """The run's R_MA window: ``rma_episodes`` when given; else the paper's share (1/15) of the run's episodes
    (``total_episodes``), or of its steps when only ``total_steps`` caps it (episodes have no fixed length)."""
    if model.rma == "off":
        return RmaWindow(0)
    if model.rma == "all":
        return RmaWindow(None)
    if model.rma_episodes:
        return RmaWindow(model.rma_episodes)
    if train.total_episodes:
        return RmaWindow(max(1, round(RMA_SHARE * train.total_episodes)))
    return RmaWindow(None, close_step=max(1, round(RMA_SHARE * train.total_steps)))


def reward_config(model: ModelConfig, window: RmaWindow | None = None, base: RewardConfig | None = None
                  ) -> RewardConfig:
    """The env's reward for this model over the run's reward values ``base``: its own R_MA terms only, paid in
    ``window`` (default: the model's own ``rma_episodes``, or the paper's 0.2M episodes where that is left to the
    run)."""
    paid = set(model.reward_terms())
    zeroed = {term: 0.0 for term in REWARD_TERMS if term not in paid}
    extra = tuple((t, _weight(model, t)) for t in model.reward_terms() if t not in REWARD_TERMS)
    if window is None:
        window = RmaWindow({"off": 0, "all": None, "early": model.rma_episodes or PAPER_META_ABILITY_EPISODES}[model.rma])
    return dataclasses.replace(base or RewardConfig(), **zeroed, meta_ability_episodes=window.episodes, extra=extra)


def _weight(model: ModelConfig, name: str) -> float:
    """A plug-in term's weight: its thinking's option when it names one, else the term's own."""
    term = reward_term(name)
    return float(getattr(model, term.weight_option)) if term.weight_option else term.weight


def close_rma_window(env: Any, window: RmaWindow) -> None:
    """Tell a training env (in-process, worker or single) the episodes a closed window holds."""
    env.set_meta_ability_episodes(window.episodes)


def open_dataset(data: str | Path) -> OfflineDataset:
    """The dataset folder, or an error that says how to build the default one."""
    path = Path(data)
    if not path.is_dir():
        raise MissingFileError(f"training option 'data': no dataset at {path}; build it with `mtnav data build "
                                f"--out {path}` (or run `mtnav quickstart`, which builds data/ithor)")
    return OfflineDataset(path)


class SeenGoalsProvider(SceneProvider):
    """Scenes whose training goals are only the seen classes of a zero-shot split (per room type)."""

    def __init__(self, source: Any, split: str) -> None:
        super().__init__(source)
        self.zs_split = split
        self._masked: dict[str, TaskScene] = {}

    def __getitem__(self, name: str) -> TaskScene:
        scene = self._masked.get(name)
        if scene is None:
            base = super().__getitem__(name)
            allowed = np.zeros(NUM_CLASSES, bool)
            allowed[[CLASS_INDEX[c] for c in seen_goals(self.zs_split, base.room_type)]] = True
            scene = copy.copy(base)
            scene.__dict__.pop("start_states", None)  # recomputed from the masked goals
            scene.__dict__["reachable_classes"] = base.reachable_classes & allowed
            self._masked[name] = scene
        return scene


def train_scenes(dataset: OfflineDataset, rank: int = 0, world: int = 1) -> list[str]:
    """This rank's share of the training split (every ``world``-th scene), so ranks explore different scenes."""
    scenes = dataset.split_scenes("train")
    if not scenes:
        raise DataError(f"{dataset.root}: no training scenes (the train split is empty)")
    share = scenes[rank::world] if len(scenes) >= world else scenes
    return share


def train_task(train: TrainConfig, model: ModelConfig) -> TaskConfig:
    """The training task: the run's task options, paying this model's reward in the run's R_MA window (an open
    window pays until the trainer closes it)."""
    return train.task_config("train", reward_config(model, rma_window(train, model), train.task.rewards))


def make_train_env(dataset: OfflineDataset, train: TrainConfig, model: ModelConfig, num_envs: int,
                   scenes: Sequence[str], copy_obs: bool = True, cells: bool | None = False
                   ) -> VectorObjectNavEnv | WorkerVectorEnv:
    """A training vector env paying this model's reward: in this process, or with ``env_workers=K`` split over K
    worker processes (each reopens the dataset at ``train.data``; ``copy_obs=False`` when the caller moves each
    observation to another device before the next step). ``cells``: the maps as cells (None: where the scenes
    allow it; see :class:`~mtnav.env.vector.VectorObjectNavEnv`)."""
    if train.env_workers > 0:
        factory = functools.partial(_worker_env, train, model, tuple(scenes), cells=cells)
        return WorkerVectorEnv(factory, num_envs, min(train.env_workers, num_envs), copy=copy_obs)
    return _local_train_env(dataset, train, model, num_envs, scenes, cells)


def _worker_env(train: TrainConfig, model: ModelConfig, scenes: tuple[str, ...], num_envs: int,
                cells: bool | None = False) -> VectorObjectNavEnv:
    """One env worker's share (module level, so it pickles into a spawned worker)."""
    return _local_train_env(open_dataset(train.data), train, model, num_envs, scenes, cells)


def _local_train_env(dataset: OfflineDataset, train: TrainConfig, model: ModelConfig, num_envs: int,
                     scenes: Sequence[str], cells: bool | None = False) -> VectorObjectNavEnv:
    provider = SeenGoalsProvider(dataset, model.zs_split) if model.zero_shot else SceneProvider(dataset)
    cfg = train_task(train, model)
    table = class_embeddings(model)
    env = VectorObjectNavEnv(provider, num_envs, config=cfg, train_scenes=list(scenes), embeddings=table, cells=cells,
                             sensors=model.sensors())
    env.set_zero_shot(zero_shot_view(model, "train", embeddings=table))  # the unseen classes never detected
    return env


def class_embeddings(model: ModelConfig) -> np.ndarray | None:
    """The (22, E) target embeddings a zero-shot model's env adds to observations; None otherwise."""
    if not model.zero_shot:
        return None
    from mtnav.models.embeddings import class_embedding_matrix

    return class_embedding_matrix(model.embeddings, model.embedding_dim).numpy()


def observation_tensors(obs: dict[str, np.ndarray], device: torch.device,
                        keys: Sequence[str] | None = None) -> dict[str, torch.Tensor]:
    """The env's numpy batch as tensors on ``device`` (zero-copy on CPU), only the keys the model reads (a
    zero-shot model's view of its target is the env's: :mod:`mtnav.env.zeroshot`)."""
    out = {}
    for key in keys if keys is not None else obs:
        arr = obs[key]
        t = torch.from_numpy(arr if arr.flags.writeable else arr.copy())
        out[key] = t.to(device, non_blocking=True)
    return out
