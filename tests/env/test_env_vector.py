"""VectorObjectNavEnv: same numbers as the single env, same-step autoreset, eval queues, Gymnasium wrappers."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.wrappers.vector import RecordEpisodeStatistics

from mtnav.constants import DONE, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.config.task import TaskConfig
from mtnav.env.episodes import EpisodeSpec
from mtnav.env.task import ObjectNavEnv
from mtnav.testing.toy import BOWL, SINK, toy_scene, toy_state
from mtnav.env.vector import VectorObjectNavEnv

M, L, R, D = MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, DONE
START = toy_state(0, 90, 0)
BOWL_EP = EpisodeSpec("FloorPlan1", START, BOWL, "bowl")
SINK_EP = EpisodeSpec("FloorPlan201", toy_state(0, 180, 30), SINK, "sink")  # Sink in view from the start


def scenes():
    return {"FloorPlan1": toy_scene("FloorPlan1"), "FloorPlan201": toy_scene("FloorPlan201")}


def test_vector_matches_single_env_step_by_step():
    script = [M, L, R, L, L, M, M, D]
    venv = VectorObjectNavEnv(scenes(), 3)
    obs, _ = venv.reset(options={"episodes": [BOWL_EP] * 3})
    env = ObjectNavEnv(scenes())
    single, _ = env.reset(options={"episode": BOWL_EP})
    for a in script:
        for k, v in single.items():
            np.testing.assert_allclose(obs[k][1], v, err_msg=k)
        obs, reward, terminated, truncated, info = venv.step(np.full(3, a))
        single, r1, t1, _, i1 = env.step(a)
        assert reward[1] == pytest.approx(r1) and terminated[1] == t1
    assert info["_episode_metrics"].all()
    got = info["episode_records"][2]
    want = i1["episode_metrics"]
    for k in ("success", "spl", "ssr", "nsnpl", "rep", "cp", "reward", "ep_length", "first_seen", "best_length"):
        assert got[k] == pytest.approx(want[k]), k
    assert info["episode_metrics"]["spl"] == pytest.approx([5 / 8] * 3)


def test_same_step_autoreset_returns_new_episode_and_final_obs():
    venv = VectorObjectNavEnv(scenes(), 2, config=TaskConfig(mode="eval"),
                              episodes=[BOWL_EP, SINK_EP, SINK_EP, BOWL_EP])
    obs, info = venv.reset()
    assert list(obs["target"]) == [BOWL, SINK]
    obs, reward, terminated, truncated, info = venv.step(np.array([R, D]))
    assert list(terminated) == [False, True] and reward[1] == pytest.approx(5.0)
    assert info["_final_obs"].tolist() == [False, True]
    assert info["final_obs"][1]["target"] == SINK
    assert info["episode_records"][1]["episode_id"] == "sink" and info["episode_records"][1]["success"] == 1.0
    assert obs["target"][1] == SINK and obs["history_count"][1] == 1  # the third episode has begun
    obs, *_ = venv.step(np.array([R, D]))
    assert obs["target"][1] == BOWL and obs["history_count"][0] == 3
    # env 1 runs the last episode; env 0 finishes its first and has nothing left
    obs, _, terminated, _, info = venv.step(np.array([D, R]))
    assert terminated[0] and info["active"].tolist() == [False, True]
    assert not obs["image"][0].any() and obs["history_count"][0] == 0
    obs, _, terminated, _, info = venv.step(np.array([5, D]))  # an idle env's action is ignored
    assert terminated.tolist() == [False, True] and not info["active"].any()
    with pytest.raises(RuntimeError, match="all evaluation episodes have finished"):
        venv.step(np.array([R, R]))


def test_oracle_actions_score_perfectly():
    venv = VectorObjectNavEnv(scenes(), 8)
    venv.reset(seed=0)
    done = []
    for _ in range(200):
        *_, info = venv.step(venv.optimal_actions())
        if info.get("_episode_records") is not None:
            done += [m for m in info["episode_records"][info["_episode_records"]]]
    assert len(done) > 50
    assert all(m["success"] == 1.0 and m["spl"] == 1.0 and m["cp"] == 0.0 and m["rep"] == 0.0 for m in done)
    assert all(m["nsnpl"] == 1.0 for m in done)


def test_gymnasium_record_episode_statistics_wraps_it():
    venv = RecordEpisodeStatistics(VectorObjectNavEnv(scenes(), 2))
    venv.reset(options={"episodes": [BOWL_EP, BOWL_EP]})
    for a in [M, L, L, M]:
        *_, info = venv.step(np.array([a, a]))
    *_, info = venv.step(np.array([M, D]))  # env 1: a failed Done after 5 actions
    assert info["_episode"].tolist() == [False, True]
    assert info["episode"]["l"][1] == 5 == info["episode_metrics"]["l"][1]
    assert info["episode"]["r"][1] == pytest.approx(info["episode_metrics"]["r"][1])


def test_bad_actions_and_options():
    venv = VectorObjectNavEnv(scenes(), 2)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.array([0, 0]))
    venv.reset(seed=1)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        venv.step(np.array([0, 0, 0]))
    with pytest.raises(ValueError, match="env 1 must be in 0..5"):
        venv.step(np.array([0, 6]))
    with pytest.raises(ValueError, match="integers"):
        venv.step(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"seed": 3})
    with pytest.raises(ValueError, match="Toaster is visible from no state"):
        venv.reset(options={"episodes": [BOWL_EP, EpisodeSpec("FloorPlan1", START, 21)]})


def test_training_episodes_truncate_at_30_and_count_the_schedule():
    venv = VectorObjectNavEnv(scenes(), 4)
    venv.reset(seed=0)
    lengths = []
    for _ in range(90):
        *_, info = venv.step(np.full(4, R))  # turning in place never ends an episode early
        if "episode_metrics" in info:
            lengths += info["episode_metrics"]["l"][info["_episode_metrics"]].tolist()
    assert lengths == [30] * 12
    assert venv.training_episodes == 16  # 4 at reset + 12 autoresets


def test_bank_expands_compact_scenes_in_one_call_equal_to_each_scene(test_dataset):
    from mtnav.env.bank import SceneBank
    from mtnav.env.scenes import SceneProvider
    from mtnav.offline.compact import shared_tables
    from mtnav.offline.reader import OfflineDataset

    provider = SceneProvider(OfflineDataset(test_dataset))
    bank = SceneBank(provider, provider.names)
    assert bank._tables is not None  # the one-call path is the one in use
    calls = []
    expand = bank._tables.expand_resnet
    bank._tables = type("Counting", (), {"expand_resnet": lambda self, *a, **k: calls.append(1) or expand(*a, **k)})()
    rng = np.random.default_rng(0)
    states = np.concatenate([rng.integers(bank.offsets[k], bank.offsets[k + 1], 5) for k in range(len(bank))])
    states = np.r_[rng.permutation(states), states[:1]]  # scenes interleaved, a state twice, a scene once
    image, objects = bank.features(states)
    assert len(calls) == 1 and image.shape == (len(states), 512, 7, 7)
    for i, g in enumerate(states.tolist()):
        k = int(bank.scene_of[g])
        local = g - int(bank.offsets[k])
        np.testing.assert_array_equal(image[i], bank.scenes[k].data.resnet(local)[0])
        np.testing.assert_array_equal(objects[i], bank.scenes[k].data.object_matrix(local)[0])
    # the scenes' object rows are held once: each scene's table views the bank's pooled array
    assert all(s.data.features.object_table._rows.base is bank._object_rows for s in bank.scenes)
    # a store that caches its maps (or any other kind of store) takes the per-scene path
    stores = [s.data.features for s in bank.scenes]
    assert shared_tables(stores) is not None and shared_tables(stores + [object()]) is None


def test_vector_env_on_compact_data_observes_what_the_single_env_does(test_dataset):
    from mtnav.env.episodes import sample_training_episode
    from mtnav.env.scenes import SceneProvider
    from mtnav.offline.reader import OfflineDataset

    provider = SceneProvider(OfflineDataset(test_dataset))
    names = provider.names
    rng = np.random.default_rng(3)
    specs = [sample_training_episode(rng, provider, names) for _ in range(6)]
    venv = VectorObjectNavEnv(provider, 6, train_scenes=names)
    obs, _ = venv.reset(options={"episodes": specs})
    script = [M, L, M, M, R, M]
    frames = [obs]
    for a in script:
        frames.append(venv.step(np.full(6, a))[0])
    env = ObjectNavEnv(provider, train_scenes=names)
    for i, spec in enumerate(specs):
        single, _ = env.reset(options={"episode": spec})
        for t, a in enumerate([None, *script]):
            if a is not None:
                single = env.step(a)[0]
            for k, v in single.items():
                np.testing.assert_array_equal(frames[t][k][i], v, err_msg=f"{k} env {i} step {t}")


def test_bank_names_the_scene_whose_view_code_is_outside_the_vocabulary(test_dataset):
    from mtnav.env.bank import SceneBank
    from mtnav.env.scenes import SceneProvider
    from mtnav.offline.reader import OfflineDataset
    from mtnav.perception.vocabulary import N_CODES

    provider = SceneProvider(OfflineDataset(test_dataset))
    bank = SceneBank(provider, provider.names)
    bank._all_codes = bank._all_codes.astype(np.int64)  # a copy: the stores' own codes stay as they are
    bank._all_codes[int(bank.offsets[2]) + 1, 5] = N_CODES
    with pytest.raises(ValueError, match=f"scene {bank.names[2]}: view code {N_CODES} outside the vocabulary"):
        bank.cell_table
