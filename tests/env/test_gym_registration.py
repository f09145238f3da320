"""``gymnasium.make`` and ``gymnasium.make_vec`` build the task from a dataset folder, as Gymnasium users expect."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mtnav.gym  # noqa: F401  (registers mtnav/ObjectNav-v0)
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv


def test_make_train_and_val(test_dataset):
    env = gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split="train")
    assert isinstance(env.unwrapped, ObjectNavEnv) and env.unwrapped.config.mode == "train"
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(1)
    assert np.isfinite(reward)
    val = gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split="val", episodes=2)
    first = val.unwrapped._episodes[0]
    _, info = val.reset()
    assert val.unwrapped.config.mode == "eval" and info["episode_id"] == first.episode_id
    assert val.unwrapped.episode_account["listed"] >= 2


def test_make_vec(test_dataset):
    venv = gymnasium.make_vec("mtnav/ObjectNav-v0", num_envs=3, vectorization_mode="vector_entry_point",
                              data=test_dataset, split="train")
    assert isinstance(venv, VectorObjectNavEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=1)
    obs, reward, *_ = venv.step(np.zeros(3, np.int64))
    assert reward.shape == (3,) and obs["image"].shape[0] == 3


def test_module_prefix_imports_and_bad_split_is_named(test_dataset):
    env = gymnasium.make("mtnav.gym:mtnav/ObjectNav-v0", data=test_dataset)
    assert isinstance(env.unwrapped, ObjectNavEnv)
    with pytest.raises(ValueError, match="split must be one of"):
        gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split="holdout")
