"""Gymnasium's promises on every split: ``reset(seed=s)`` restarts deterministically, and ``check_env`` passes."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mtnav.gym  # noqa: F401  (registers mtnav/ObjectNav-v0)
from mtnav.constants import MOVE_AHEAD, ROTATE_LEFT


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("split", ["train", "val", "test"])
def test_reset_with_a_seed_restarts_the_same_episode(test_dataset, split):
    env = gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split=split, episodes=5).unwrapped
    first, info = env.reset(seed=7)
    for a in (ROTATE_LEFT, MOVE_AHEAD, ROTATE_LEFT):  # never Done: the episode runs on
        env.step(a)
    env.reset()  # the next episode of the list (or a new draw)
    again, info_again = env.reset(seed=7)
    assert _same(first, again)
    assert (info["scene"], info["state"], info["target_name"], info["episode_id"]) == \
        (info_again["scene"], info_again["state"], info_again["target_name"], info_again["episode_id"])


@pytest.mark.parametrize("split", ["val", "test"])
def test_an_unseeded_reset_runs_the_list_in_order(test_dataset, split):
    env = gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split=split, episodes=3).unwrapped
    ids = [env.reset(seed=0)[1]["episode_id"]] + [env.reset()[1]["episode_id"] for _ in range(2)]
    assert ids == [s.episode_id for s in env._episodes[:3]] and len(set(ids)) == 3


@pytest.mark.parametrize("split", ["val", "test"])
def test_check_env_passes_on_the_evaluation_splits(test_dataset, split):
    env = gymnasium.make("mtnav/ObjectNav-v0", data=test_dataset, split=split).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*render.*")
        check_env(env)
