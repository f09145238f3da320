"""ObjectNavEnv on the toy corridor (mtnav.testing.toy): protocol, observation, rewards on scripted walks, check_env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from mtnav.constants import CLASS_INDEX, DONE, LOOK_UP, MOVE_AHEAD, NUM_CLASSES, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.config.task import TaskConfig
from mtnav.env.episodes import EpisodeSpec
from mtnav.config.task import RewardConfig
from mtnav.env.task import ObjectNavEnv
from mtnav.testing.toy import BOWL, SINK, toy_scene, toy_state

M, L, R, D = MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, DONE
START = toy_state(0, 90, 0)  # first cell, facing east (a wall), looking ahead
# bump east, turn left, back right (revisit), left (revisit), left: facing north, Bowl detected (0.8),
# two moves north (the second reaches the success map), Done.
SCRIPT = [M, L, R, L, L, M, M, D]
OBS_KEYS = {"image", "objects", "target", "pose", "last_action_success", "tomg", "tomg_count", "history",
            "history_count", "obstacles", "obstacle_count"}


def make(mode="train", rewards=None, **kw) -> ObjectNavEnv:
    scenes = {"FloorPlan1": toy_scene("FloorPlan1"), "FloorPlan201": toy_scene("FloorPlan201")}
    cfg = TaskConfig(mode=mode, rewards=rewards or RewardConfig())
    return ObjectNavEnv(scenes, config=cfg, **kw)


def run(env, actions, scene="FloorPlan1", start=START, target="Bowl"):
    obs, info = env.reset(seed=0, options={"scene": scene, "start": start, "target": target})
    out = []
    for a in actions:
        out.append(env.step(a))
    return obs, out


def test_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning of Gymnasium's checker either (render-mode note aside)
        warnings.filterwarnings("ignore", message=".*render.*")
        check_env(make())


def test_scripted_walk_with_meta_ability_reward():
    _, steps = run(make(), SCRIPT)
    rewards = [s[1] for s in steps]
    # R_B:  0 (MoveAhead output, bonus paid although it bumps), -.01, -.01, -.01, -.01, 0 (move), 0 (move), +5
    # R_MA: R_o -.01 | 0 | R_e -.01 | R_e -.01 | 0 (Bowl detected but not visible from there: not "correctly
    # identified"; not yet located: no R_n) | R_n (still not visible) | R_s + R_n (visible now) | R_s
    assert rewards == pytest.approx([-0.01, -0.01, -0.02, -0.02, -0.01, 0.01, 0.02, 5.01])
    assert [s[2] for s in steps] == [False] * 7 + [True]
    m = steps[-1][4]["episode_metrics"]
    assert m["success"] == 1.0 and m["best_length"] == 5 and m["ep_length"] == 8
    assert m["spl"] == pytest.approx(5 / 8)
    assert m["first_seen"] == 5 and m["nav_best_length"] == 3 and m["nsnpl"] == 1.0
    assert m["cp"] == pytest.approx(1 / 8)
    # 5 distinct states in 8 actions: appendix REP 3/8; two moves back into visited states: REP_path 2/8
    assert m["rep"] == pytest.approx(3 / 8) and m["rep_path"] == pytest.approx(2 / 8)
    assert m["reward"] == pytest.approx(sum(rewards))


def test_earlier_reward_rules_restore_earlier_rewards():
    """move_ahead_on_collision=False and search_reward=detected give this project's earlier rewards exactly."""
    old = RewardConfig(move_ahead_on_collision=False, search_reward="detected")
    _, steps = run(make(rewards=old), SCRIPT)
    assert [s[1] for s in steps] == pytest.approx([-0.02, -0.01, -0.02, -0.02, 0.0, 0.02, 0.02, 5.01])
    with pytest.raises(ValueError, match="search_reward"):
        RewardConfig(search_reward="always")


@pytest.mark.parametrize("term, expected", [
    ("search", [0, 0, 0, 0, 0, 0, 0.01, 0.01]),
    ("navigation", [0, 0, 0, 0, 0, 0.01, 0.01, 0]),
    ("exploration", [0, 0, -0.01, -0.01, 0, 0, 0, 0]),
    ("obstacle", [-0.01, 0, 0, 0, 0, 0, 0, 0]),
])
def test_each_meta_ability_term_alone(term, expected):
    zero = dict(search=0.0, navigation=0.0, exploration=0.0, obstacle=0.0)
    only = RewardConfig(**{**zero, term: RewardConfig().__getattribute__(term)})
    base = [0.0, -0.01, -0.01, -0.01, -0.01, 0.0, 0.0, 5.0]
    _, steps = run(make(rewards=only), SCRIPT)
    assert [s[1] for s in steps] == pytest.approx([b + e for b, e in zip(base, expected)])


def test_schedule_turns_meta_ability_reward_off():
    env = make(rewards=RewardConfig(meta_ability_episodes=1))
    _, first = run(env, SCRIPT)
    _, second = run(env, SCRIPT)
    assert first[-1][1] == pytest.approx(5.01)
    assert [s[1] for s in second] == pytest.approx([0.0, -0.01, -0.01, -0.01, -0.01, 0.0, 0.0, 5.0])
    assert env.training_episodes == 2
    env.reset(options={"training_episode": 0, "scene": "FloorPlan1", "start": START, "target": "Bowl"})
    assert env.step(M)[1] == pytest.approx(-0.01)  # a trainer's global count turns R_o back on
    evaluating = make(mode="eval", rewards=RewardConfig(meta_ability_episodes=None))
    _, steps = run(evaluating, SCRIPT)
    assert steps[0][1] == pytest.approx(0.0)  # never R_MA when evaluating


def test_failed_done_and_collision_keep_state():
    env = make(rewards=RewardConfig(meta_ability_episodes=0))
    _, steps = run(env, [M, LOOK_UP, D])
    assert [s[4]["collided"] for s in steps] == [True, True, False]  # LookUp at horizon 0 fails too
    assert [s[4]["state"] for s in steps] == [START] * 3
    obs, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and not info["success"] and reward == pytest.approx(-0.01)
    assert info["episode_metrics"]["cp"] == pytest.approx(1 / 3)  # the bump counts, the failed LookUp does not
    assert info["episode_metrics"]["failed_actions"] == 2


def test_collision_rule_any_counts_failed_look_up_for_cp_and_obstacle_reward():
    obstacle_only = RewardConfig(search=0.0, navigation=0.0, exploration=0.0, meta_ability_episodes=None)
    for rule, cp, r_lookup in (("move_ahead", 1 / 3, -0.01), ("any", 2 / 3, -0.02)):
        scenes = {"FloorPlan1": toy_scene("FloorPlan1")}
        env = ObjectNavEnv(scenes, config=TaskConfig(collisions=rule, rewards=obstacle_only))
        _, steps = run(env, [M, LOOK_UP, D])
        assert steps[0][1] == pytest.approx(0.0 - 0.01)  # bump: bonus paid, R_o under both rules
        assert steps[1][1] == pytest.approx(r_lookup)  # the failed LookUp is R_o only under "any"
        assert steps[-1][4]["episode_metrics"]["cp"] == pytest.approx(cp)
    with pytest.raises(ValueError, match="collisions"):
        TaskConfig(collisions="walls")
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(R)


def test_truncation_lengths_per_mode_and_room():
    for mode, scene, limit in (("train", "FloorPlan1", 30), ("eval", "FloorPlan1", 100), ("eval", "FloorPlan201", 200)):
        env = make(mode=mode)
        env.reset(options={"scene": scene, "start": START, "target": "Bowl"})
        for t in range(1, limit + 1):
            _, _, terminated, truncated, info = env.step(R)
            assert not terminated and truncated == (t == limit)
        assert info["episode_metrics"]["ep_length"] == limit and info["episode_metrics"]["success"] == 0.0


@pytest.mark.parametrize("action", [6, -1, 1.0, "MoveAhead", np.array([1, 2]), True])
def test_invalid_actions_are_refused(action):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_numpy_integer_actions_are_accepted():
    env = make()
    env.reset(options={"scene": "FloorPlan1", "start": START, "target": "Bowl"})
    assert env.step(np.int64(L))[4]["state"] == toy_state(0, 45, 0)
    assert env.step(np.array([L]))[4]["state"] == toy_state(0, 0, 0)


def test_observation_holds_nothing_privileged():
    env = make()
    obs, steps = run(env, [M, L, L, M])
    assert set(obs) == OBS_KEYS
    assert obs["target"] == BOWL and obs in env.observation_space
    np.testing.assert_array_equal(obs["pose"], [0, 0, 90, 0])
    assert np.all(obs["image"] == START / 100)
    obj = obs["objects"]
    assert obj.shape == (NUM_CLASSES, 262) and obj[BOWL, 261] == 1 and obj[:, 261].sum() == 1
    assert not obj[:, :261].any()  # facing the east wall: nothing detected
    bumped = steps[0][0]
    assert bumped["last_action_success"][0] == 0.0
    assert int(bumped["obstacle_count"]) == 1 and np.allclose(bumped["obstacles"][0], [0.25, 0.0])
    north = steps[2][0]  # facing north at the first cell: Bowl detected at 0.8, a TOMG node
    assert north["last_action_success"][0] == 1.0
    np.testing.assert_allclose(north["objects"][BOWL, 256:261], [0.1, 0.2, 0.3, 0.4, 0.8])
    assert int(north["tomg_count"]) == 1
    np.testing.assert_allclose(north["tomg"][0], [0.1, 0.2, 0.3, 0.4, 0.8, 0, 0, 0, 0])
    moved = steps[3][0]
    np.testing.assert_allclose(moved["pose"], [0, 0.25, 0, 0])
    assert int(moved["history_count"]) == 5 and int(moved["tomg_count"]) == 2
    info = steps[3][4]
    assert info["distance"] == 2 and info["seen"]  # privileged facts live in info


def test_eval_mode_runs_the_list_in_order():
    specs = [EpisodeSpec("FloorPlan1", START, BOWL, "a"), EpisodeSpec("FloorPlan201", toy_state(0, 180, 30), SINK, "b")]
    env = make(mode="eval", episodes=specs)
    _, info = env.reset()
    assert info["episode_id"] == "a"
    _, info = env.reset()
    assert info["episode_id"] == "b" and info["distance"] == 1  # the Sink is in view from its start
    assert env.step(D)[4]["episode_metrics"]["success"] == 1.0
    with pytest.raises(RuntimeError, match="all 2 evaluation episodes"):
        env.reset()


def test_bad_episodes_give_clear_errors():
    env = make()
    with pytest.raises(ValueError, match="Toaster is visible from no state"):
        env.reset(options={"scene": "FloorPlan1", "start": START, "target": "Toaster"})
    with pytest.raises(ValueError, match="unknown class 'Spoon'"):
        env.reset(options={"scene": "FloorPlan1", "start": START, "target": "Spoon"})
    with pytest.raises(KeyError, match="unknown scene 'FloorPlan9'"):
        env.reset(options={"scene": "FloorPlan9", "start": START, "target": "Bowl"})
    with pytest.raises(ValueError, match="start state 640"):
        env.reset(options={"scene": "FloorPlan1", "start": 640, "target": "Bowl"})
    with pytest.raises(ValueError, match="unknown reset option.*goal"):
        env.reset(options={"goal": "Bowl"})


def test_training_episodes_follow_the_peers_sampling():
    env = make()
    seen = set()
    for k in range(200):
        _, info = env.reset(seed=k)
        s = info["state"]
        assert int(round(float(env._scene.poses[s, 3]))) == 0  # horizon 0
        assert info["distance"] >= 1  # a reachable goal
        seen.add((info["scene"], info["target_name"]))
    assert seen == {(s, t) for s in ("FloorPlan1", "FloorPlan201") for t in ("Bowl", "Sink")}
    a, b = make(), make()
    assert a.reset(seed=7)[1] == b.reset(seed=7)[1]


def test_training_draws_from_the_training_split_only():
    scenes = {"FloorPlan1": toy_scene("FloorPlan1"), "FloorPlan21": toy_scene("FloorPlan21")}  # train, val
    env = ObjectNavEnv(scenes)
    assert env.train_scenes == ["FloorPlan1"]
    assert {env.reset(seed=k)[1]["scene"] for k in range(30)} == {"FloorPlan1"}
    with pytest.raises(ValueError, match="no training scene among the 1 scenes"):
        ObjectNavEnv({"FloorPlan21": toy_scene("FloorPlan21")})
    assert ObjectNavEnv(scenes, train_scenes=["FloorPlan21"]).reset(seed=0)[1]["scene"] == "FloorPlan21"


def test_target_embedding_for_zero_shot():
    table = np.arange(NUM_CLASSES * 3, dtype=np.float32).reshape(NUM_CLASSES, 3)
    env = make(embeddings=table)
    obs, _ = env.reset(options={"scene": "FloorPlan1", "start": START, "target": "Sink"})
    np.testing.assert_array_equal(obs["target_embedding"], table[CLASS_INDEX["Sink"]])
    with pytest.raises(ValueError, match="embeddings lack target class"):
        make(embeddings={"Bowl": [1.0]})


def test_gymnasium_sync_vector_env_wraps_it():
    venv = gym.vector.SyncVectorEnv([make, make])
    obs, _ = venv.reset(seed=3)
    assert obs["image"].shape == (2, 512, 7, 7) and obs["tomg"].shape == (2, 27, 9)
    for _ in range(40):
        obs, reward, terminated, truncated, info = venv.step(np.array([R, L]))
    assert obs in venv.observation_space
