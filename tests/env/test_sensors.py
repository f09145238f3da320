"""The sensor registry: the env's own keys declared, an added sensor given by both envs with the values of the step.

The two sensors registered here are computed independently by the test from the actions it sends and the
collisions the env reports.
"""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.config.task import MemoryConfig
from mtnav.constants import DONE, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.contracts import (CORE_SENSORS, NO_ACTION, Sensor, StepView, ThinkingSpec, register_sensor, register_spec,
                             sensor)
from mtnav.env.episodes import EpisodeSpec
from mtnav.env.spaces import observation_space
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.models.observation import dummy_observation
from mtnav.testing.toy import BOWL, toy_scene, toy_state

M, L, R, D = MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, DONE
EPISODE = EpisodeSpec("FloorPlan1", toy_state(0, 90, 0), BOWL, "bowl")


def _moves(step: StepView) -> np.ndarray:
    return np.stack((step.action.astype(np.float32), step.moved.astype(np.float32)), axis=1)


MOVES = register_sensor(Sensor("test_moves", (2,), _moves, help="the last action and whether it moved"))
STEPS = register_sensor(Sensor("test_steps", (), lambda step: step.steps, dtype="int64"))
BAD = register_sensor(Sensor("test_bad_shape", (3,), lambda step: np.zeros((len(step.action), 2), np.float32)))


def scenes():
    return {"FloorPlan1": toy_scene("FloorPlan1"), "FloorPlan201": toy_scene("FloorPlan201")}


def test_every_key_the_env_gives_is_a_declared_core_sensor():
    keys = set(observation_space(MemoryConfig(), embedding_dim=8))
    keys |= set(observation_space(MemoryConfig(), cell_rows=10))
    assert keys == set(CORE_SENSORS)
    assert all(sensor(k).core for k in keys)


def test_the_vector_env_gives_an_added_sensor_with_the_step_s_values():
    env = VectorObjectNavEnv(scenes(), 2, sensors=["test_moves", "test_steps"])
    assert env.single_observation_space["test_moves"].shape == (2,)
    assert env.single_observation_space["test_steps"].dtype == np.int64
    obs, _ = env.reset(options={"episodes": [EPISODE, EPISODE]})
    np.testing.assert_array_equal(obs["test_moves"], [[NO_ACTION, 1], [NO_ACTION, 1]])
    steps = np.zeros(2, np.int64)
    for a in ([M, L], [R, M], [M, M], [L, D]):
        obs, _, terminated, truncated, info = env.step(np.array(a))
        steps += 1
        ended = terminated | truncated
        moved = ~info["collided"]
        want = np.stack((np.array(a, np.float32), moved.astype(np.float32)), axis=1)
        want[ended] = [NO_ACTION, 1]  # the autoreset's first observation of the next episode
        steps[ended] = 0
        np.testing.assert_array_equal(obs["test_moves"], want)
        np.testing.assert_array_equal(obs["test_steps"], steps)
        for i in np.flatnonzero(ended):  # the ended episode's last observation keeps its own values
            assert info["final_obs"][i]["test_moves"][0] == a[i]
    assert env.observation_space.contains(obs)


def test_the_single_env_gives_the_vector_env_s_values():
    script = [M, L, M, R, M, M]
    venv = VectorObjectNavEnv(scenes(), 1, sensors=["test_moves", "test_steps"])
    vobs, _ = venv.reset(options={"episodes": [EPISODE]})
    env = ObjectNavEnv(scenes(), sensors=["test_moves", "test_steps"])
    obs, _ = env.reset(options={"episode": EPISODE})
    for a in script:
        for key in ("test_moves", "test_steps"):
            np.testing.assert_array_equal(obs[key], vobs[key][0])
        assert env.observation_space[key].contains(obs[key])
        vobs, *_ = venv.step(np.array([a]))
        obs, *_ = env.step(a)
    assert obs["test_steps"] == len(script)


def test_a_sensor_that_breaks_its_declaration_is_named():
    env = VectorObjectNavEnv(scenes(), 2, sensors=["test_bad_shape"])
    with pytest.raises(ValueError, match="sensor 'test_bad_shape' returned shape"):
        env.reset(options={"episodes": [EPISODE, EPISODE]})


def test_names_are_checked_where_they_are_declared():
    with pytest.raises(ValueError, match="one of the env's own keys"):
        register_sensor(Sensor("pose", (4,), lambda step: step.pose))
    with pytest.raises(ValueError, match="unknown sensor 'no_such'"):
        VectorObjectNavEnv(scenes(), 1, sensors=["no_such"])
    with pytest.raises(ValueError, match="every env gives it already"):
        VectorObjectNavEnv(scenes(), 1, sensors=["pose"])
    with pytest.raises(ValueError, match="thinking 'test_blind'.*unknown sensor 'no_such'"):
        register_spec(ThinkingSpec("test_blind", sensors=("no_such",)))


def test_sensors_are_fixed_once_episodes_run():
    env = VectorObjectNavEnv(scenes(), 1)
    env.give_sensors(["test_steps"])
    assert "test_steps" in env.single_observation_space.spaces
    env.reset(options={"episodes": [EPISODE]})
    with pytest.raises(RuntimeError, match="give_sensors"):
        env.give_sensors(["test_moves"])


def test_synthetic_observations_hold_the_added_sensors():
    obs = dummy_observation(5, sensors=["test_moves", "test_steps"])
    assert obs["test_moves"].shape == (5, 2) and obs["test_steps"].shape == (5,)
    assert set(obs["test_moves"][:, 1].tolist()) <= {0.0, 1.0}
