"""The one transition rule: a hand-written trajectory, and the single and vector envs agreeing step for step."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.constants import DONE, LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT
from mtnav.config.task import TaskConfig
from mtnav.env.episodes import sample_training_episode
from mtnav.env.scenes import SceneProvider
from mtnav.env.task import ObjectNavEnv
from mtnav.testing.toy import BOWL, toy_scene, toy_state
from mtnav.env.transition import transition
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.offline.reader import OfflineDataset


def test_hand_written_trajectory_on_the_corridor():
    scene = toy_scene()
    start = toy_state(0, 90, 0)  # cell 0, facing the east wall, looking ahead
    steps = [  # action, expected state, failed, success
        (MOVE_AHEAD, start, True, False),  # the wall: no edge
        (LOOK_UP, start, True, False),  # already at the top horizon
        (LOOK_DOWN, toy_state(0, 90, 30), False, False),
        (ROTATE_LEFT, toy_state(0, 45, 30), False, False),
        (ROTATE_LEFT, toy_state(0, 0, 30), False, False),
        (MOVE_AHEAD, toy_state(1, 0, 30), False, False),
        (MOVE_AHEAD, toy_state(2, 0, 30), False, False),
        (DONE, toy_state(2, 0, 30), False, True),  # the Bowl is visible from there
    ]
    s = start
    env = ObjectNavEnv({"FloorPlan1": scene})
    env.reset(options={"scene": "FloorPlan1", "start": start, "target": "Bowl"})
    for a, want, want_failed, want_success in steps:
        ns, failed, success = transition(scene.succ, scene.class_visible, s, a, BOWL)
        assert (int(ns), bool(failed), bool(success)) == (want, want_failed, want_success)
        _, _, _, _, info = env.step(a)
        assert (info["state"], info["collided"], info["success"]) == (want, want_failed, want_success)
        s = int(ns)
    # the same on arrays, all rows at once
    states = np.array([start, start, toy_state(2, 0, 30)])
    ns, failed, success = transition(scene.succ, scene.class_visible, states, np.array([MOVE_AHEAD, LOOK_DOWN, DONE]),
                                     np.array([BOWL] * 3))
    assert ns.tolist() == [start, toy_state(0, 90, 30), toy_state(2, 0, 30)]
    assert failed.tolist() == [True, False, False] and success.tolist() == [False, False, True]


def test_single_and_vector_env_agree_on_random_walks(test_dataset):
    ds = OfflineDataset(test_dataset)
    provider = SceneProvider(ds)
    rng = np.random.default_rng(0)
    names = provider.names
    specs = [sample_training_episode(rng, provider, names) for _ in range(4)]
    cfg = TaskConfig(mode="eval")
    venv = VectorObjectNavEnv(provider, 4, config=cfg, episodes=specs)
    singles = [ObjectNavEnv(provider, config=cfg) for _ in specs]
    vobs, _ = venv.reset(seed=0)
    sobs = [env.reset(options={"episode": spec})[0] for env, spec in zip(singles, specs)]
    done = [False] * 4
    for t in range(60):
        actions = rng.integers(0, 5, 4) if t < 59 else np.full(4, DONE)
        vobs, vr, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                continue
            obs, r, term, trunc, info = env.step(int(actions[i]))
            assert vr[i] == pytest.approx(r) and vinfo["collided"][i] == info["collided"], (t, i)
            assert vinfo["success"][i] == info["success"] and vterm[i] == term
            if term or trunc:
                done[i] = True
                got = vinfo["episode_records"][i]
                for k in ("success", "spl", "rep", "rep_path", "cp", "collisions", "ep_length", "first_seen"):
                    assert got[k] == pytest.approx(info["episode_metrics"][k]), (i, k)
            else:
                assert venv.state[i] - venv.bank.offsets[venv.scene[i]] == info["state"]
                for k, v in obs.items():
                    np.testing.assert_allclose(vobs[k][i], v, err_msg=f"step {t} env {i} {k}")
    assert all(done)


def test_vector_env_state_round_trip_continues_exactly(test_dataset):
    provider = SceneProvider(OfflineDataset(test_dataset))
    a = VectorObjectNavEnv(provider, 3)
    a.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(7):
        a.step(rng.integers(0, 6, 3))
    saved = a.state_dict()
    b = VectorObjectNavEnv(provider, 3)
    b.reset(seed=99)
    b.load_state_dict(saved)
    for _ in range(40):  # through episode ends and autoresets drawn from the restored generator
        acts = rng.integers(0, 6, 3)
        oa, ra, ta, _, ia = a.step(acts)
        ob, rb, tb, _, ib = b.step(acts)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k], err_msg=k)
    c = VectorObjectNavEnv(provider, 2)
    with pytest.raises(ValueError, match="has shape"):
        c.load_state_dict(saved)
