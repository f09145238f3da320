"""Oracle and random agents, check_env and single/vector agreement on the 4-scene AI2-THOR test dataset."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from mtnav.env.scenes import SceneProvider
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.evaluation.runner import evaluate
from mtnav.testing.datasets import TEST_SCENES, build_test_dataset
from mtnav.offline.reader import OfflineDataset


@pytest.fixture(scope="module")
def thor4(tmp_path_factory):
    return build_test_dataset(tmp_path_factory.mktemp("thor4"))


@pytest.mark.parametrize("split", ["val", "test"])
def test_oracle_is_perfect_on_every_episode(thor4, split):
    r = evaluate(thor4, "oracle", split)
    assert r["evaluated"] == r["listed"] > 0 and r["skipped"] == {}
    s = r["summary"]
    for key in ("success", "spl", "ssr", "nsnpl"):
        assert s[key] == 1.0 and (s["GreaterThan/5/count"] == 0 or s[f"GreaterThan/5/{key}"] == 1.0), key
    assert s["cp"] == 0.0 and s["rep"] == 0.0
    assert all(e["ep_length"] == e["best_length"] for e in r["episodes"])


def test_random_agent_gives_random_row_numbers(thor4):
    r = evaluate(thor4, "random", "val", seed=0)
    s = r["summary"]
    # a uniform policy stops (Done) after six actions on average, so it rarely reaches anything
    assert s["success"] < 0.5 and s["spl"] <= s["success"] <= s["ssr"]
    assert 0.0 < s["cp"] < 0.5 and 0.0 <= s["rep"] < 0.5
    assert 3.0 < s["ep_length"] < 10.0
    again = evaluate(thor4, "random", "val", seed=0)
    assert [(e["ep_length"], e["cp"]) for e in again["episodes"]] == [(e["ep_length"], e["cp"]) for e in r["episodes"]]


def test_check_env_on_compact_features(thor4):
    env = ObjectNavEnv(OfflineDataset(thor4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*render.*")
        check_env(env)


def test_vector_and_single_env_agree_on_a_random_walk(thor4):
    scenes = SceneProvider(OfflineDataset(thor4))
    assert set(scenes.names) == set(TEST_SCENES)
    venv = VectorObjectNavEnv(scenes, 2)
    obs, info = venv.reset(seed=3)
    specs = venv.current_episodes
    singles = [ObjectNavEnv(scenes) for _ in specs]
    first = [e.reset(options={"episode": s}) for e, s in zip(singles, specs)]
    rng = np.random.default_rng(0)
    for i in range(2):
        np.testing.assert_allclose(obs["image"][i], first[i][0]["image"])
    for _ in range(25):
        a = rng.integers(0, 5, size=2)  # moves only: both episodes run to their limit together
        obs, reward, terminated, truncated, info = venv.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(int(a[i]))
            assert reward[i] == pytest.approx(r) and te == terminated[i] and tr == truncated[i]
            for key in ("objects", "pose", "tomg", "tomg_count", "obstacles", "obstacle_count", "history_count"):
                np.testing.assert_allclose(obs[key][i], o[key], err_msg=key)
