"""The agent-side memories on scripted walks: TOMG threshold and FIFO, history, obstacle cells."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.env.memory import AgentMemory, cell_ahead
from mtnav.config.task import MemoryConfig

NO_BOX = np.zeros(4, np.float32)


def one(pose):
    return np.asarray(pose, np.float32)[None]


def test_cell_ahead_follows_move_delta():
    poses = np.array([[0, 0, 0, 0], [0, 0, 90, 30], [1, 1, 135, 0], [0, 0, 225, 0], [0.5, 0, 315, 0]], np.float32)
    want = [[0, 0.25], [0.25, 0], [1.25, 0.75], [-0.25, -0.25], [0.25, 0.25]]
    np.testing.assert_allclose(cell_ahead(poses), want)


def _walk(m: AgentMemory) -> None:
    m.reset(None, one([0, 0, 0, 0]), one(NO_BOX), [0.3])  # 0.3 ≤ 0.4: no TOMG node
    assert m.tomg_count[0] == 0 and m.history_count[0] == 1
    m.observe(None, one([0, 0, 0, 0]), one(NO_BOX), [0.0], [True])  # MoveAhead north fails
    m.observe(None, one([0, 0, 90, 0]), one(NO_BOX), [0.0], [False])  # RotateRight
    m.observe(None, one([0, 0, 90, 0]), one(NO_BOX), [0.0], [True])  # MoveAhead east fails
    m.observe(None, one([0, 0, 90, 0]), one(NO_BOX), [0.0], [True])  # the same wall again
    m.observe(None, one([0, 0, 45, 0]), one(NO_BOX), [0.0], [True])  # a diagonal fails


def test_scripted_walk_obstacles_and_history():
    """Every bump is a node, the same wall hit twice included (the release's obstacle graph appends one at every
    failed move), so the obstacle input changes while a greedy agent keeps bumping."""
    m = AgentMemory(1)
    _walk(m)
    assert m.obstacle_count[0] == 4
    np.testing.assert_allclose(m.obstacles[0, :4], [[0, 0.25], [0.25, 0], [0.25, 0], [0.25, 0.25]])
    assert not m.obstacles[0, 4:].any()
    assert m.history_count[0] == 6
    np.testing.assert_allclose(m.history[0, :6, 2], [0, 0, 90, 90, 90, 45])


def test_obstacles_once_each_keeps_the_earlier_rule():
    m = AgentMemory(1, MemoryConfig(obstacle_repeats=False))
    _walk(m)
    assert m.obstacle_count[0] == 3  # the same wall again: not stored twice
    np.testing.assert_allclose(m.obstacles[0, :3], [[0, 0.25], [0.25, 0], [0.25, 0.25]])


def test_runs_and_checkpoints_from_before_the_option_keep_each_obstacle_once(tmp_path):
    """A config.yaml (or a checkpoint's config) written before `memory.obstacle_repeats` existed was trained with
    each obstacle kept once: resuming or evaluating it must not change its memory; a new run gets the release's."""
    from mtnav.config.train import read_config, show_config
    from mtnav.config.train_presets import train_config

    cfg = train_config("quick")
    assert cfg.task.memory.obstacle_repeats is True
    old = show_config(cfg).replace("    obstacle_repeats: true\n", "")
    assert "obstacle_repeats" not in old
    (tmp_path / "config.yaml").write_text(old)
    assert read_config(tmp_path / "config.yaml").task.memory.obstacle_repeats is False
    (tmp_path / "config.yaml").write_text(show_config(cfg))
    assert read_config(tmp_path / "config.yaml").task.memory.obstacle_repeats is True


def test_tomg_threshold_and_fifo_oldest_first():
    m = AgentMemory(1, MemoryConfig(tomg_capacity=3))
    m.reset(None, one([0, 0, 0, 0]), one(NO_BOX), [0.0])
    for k, conf in enumerate([0.4, 0.5, 0.6, 0.7, 0.8, 0.9]):
        box = np.array([0.1 * k, 0.2, 0.3, 0.4], np.float32)
        m.observe(None, one([0.25 * k, -0.5, 180, 30]), box[None], [conf], [False])
    # 0.4 is not above the threshold; 0.5 and 0.6 were pushed out by 0.7, 0.8, 0.9
    assert m.tomg_count[0] == 3
    np.testing.assert_allclose(m.tomg[0, :, 4], [0.7, 0.8, 0.9], rtol=1e-6)
    np.testing.assert_allclose(m.tomg[0, 0], [0.3, 0.2, 0.3, 0.4, 0.7, 0.75, -0.5, 180, 30], rtol=1e-6)


def test_history_and_obstacle_fifo_drop_oldest():
    m = AgentMemory(1, MemoryConfig(history_capacity=2, obstacle_capacity=2, obstacle_repeats=False))
    m.reset(None, one([0, 0, 0, 0]), one(NO_BOX), [0.0])
    for rot in (90, 180, 270):
        m.observe(None, one([0, 0, rot, 0]), one(NO_BOX), [0.0], [True])
    np.testing.assert_allclose(m.history[0, :, 2], [180, 270])
    np.testing.assert_allclose(m.obstacles[0], [[0, -0.25], [-0.25, 0]])  # east was dropped
    assert m.history_count[0] == 2 and m.obstacle_count[0] == 2


def test_reset_of_one_env_leaves_the_others():
    m = AgentMemory(3)
    zero = np.zeros((3, 4), np.float32)
    m.reset(None, zero, zero, [0.9, 0.9, 0.9])
    m.observe(None, zero, zero, [0.9, 0.1, 0.9], [True, False, True])
    m.reset(np.array([False, False, True]), zero[:1], zero[:1], [0.0])
    assert list(m.tomg_count) == [2, 1, 0]
    assert list(m.obstacle_count) == [1, 0, 0]
    assert list(m.history_count) == [2, 2, 1]
    assert not m.tomg[2].any() and not m.obstacles[2].any()


def test_observe_one_equals_batched_observe():
    rng = np.random.default_rng(0)
    cfg = MemoryConfig(tomg_capacity=4, history_capacity=5, obstacle_capacity=3)
    a, b = AgentMemory(2, cfg), AgentMemory(2, cfg)
    start = np.zeros((2, 4), np.float32)
    a.reset(None, start, start, [0.0, 0.0])
    b.reset(None, start, start, [0.0, 0.0])
    for _ in range(40):
        pose = np.stack([rng.integers(-2, 3, 2) * 0.25, rng.integers(0, 2, 2) * 0.25,
                         rng.integers(0, 8, 2) * 45.0, rng.integers(0, 2, 2) * 30.0], 1).astype(np.float32)
        box = rng.random((2, 4)).astype(np.float32)
        conf = rng.random(2).astype(np.float32)
        conf[rng.random(2) < 0.2] = 0.4  # the threshold itself: not above it, in either path
        failed = rng.random(2) < 0.5
        a.observe(None, pose, box, conf, failed)
        for i in range(2):
            b.observe_one(i, pose[i], box[i], conf[i], bool(failed[i]))
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)


def test_arrays_are_copies_and_bad_config_is_named():
    m = AgentMemory(1)
    m.reset(None, one([0, 0, 0, 0]), one(NO_BOX), [0.9])
    snap = m.arrays(0)
    # the history keeps every state of the longest (200-step) episode and its start
    assert snap["tomg"].shape == (27, 9) and snap["history"].shape == (201, 4) and snap["obstacles"].shape == (32, 2)
    assert snap["tomg_count"].shape == () and int(snap["tomg_count"]) == 1
    m.observe(None, one([0, 0, 0, 0]), one(NO_BOX), [0.9], [False])
    assert int(snap["tomg_count"]) == 1 and not snap["tomg"][1].any()
    with pytest.raises(ValueError, match="memory.history_capacity"):
        MemoryConfig(history_capacity=-1)


def test_history_is_sized_to_the_longest_episode_and_keeps_every_step():
    from mtnav.config.task import TaskConfig

    evaluating = TaskConfig(mode="eval")
    assert evaluating.resolved_memory.history_capacity == 201  # 200-step living-room episodes plus the start
    assert TaskConfig().resolved_memory.history_capacity == 31  # training episodes end after 30 steps
    assert evaluating.with_mode("train").resolved_memory.history_capacity == 31
    assert TaskConfig(mode="eval", max_steps_eval_living_room=300).resolved_memory.history_capacity == 301
    fixed = TaskConfig(memory=MemoryConfig(history_capacity=100))  # the earlier FIFO, in both modes
    assert fixed.resolved_memory.history_capacity == fixed.with_mode("eval").resolved_memory.history_capacity == 100
    full, fifo = AgentMemory(1, evaluating.resolved_memory), AgentMemory(1, MemoryConfig(history_capacity=100))
    for m in (full, fifo):
        m.reset(None, one([0, 0, 0, 0]), one(NO_BOX), [0.0])
    for t in range(1, 201):
        for m in (full, fifo):
            m.observe(None, one([0.25 * t, 0, 0, 0]), one(NO_BOX), [0.0], [False])
    assert int(full.history_count[0]) == 201 and full.history[0, 0, 0] == 0.0  # the start is still there
    assert int(fifo.history_count[0]) == 100 and fifo.history[0, 0, 0] == pytest.approx(0.25 * 101)
