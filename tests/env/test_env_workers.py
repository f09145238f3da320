"""WorkerVectorEnv: the training envs in worker processes step exactly as the same shares in one process, round
trip their state, keep one R_MA clock, and report a failing worker by name."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from mtnav.env.workers import WorkerError, WorkerVectorEnv
from mtnav.config.train_presets import train_config
from mtnav.train.envs import _worker_env, train_scenes, open_dataset
from mtnav.train.run import train
from mtnav.train.state import env_state, set_env_state

pytestmark = pytest.mark.slow

TINY = ["rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1", "lstm_hidden=32",
        "fusion_channels=4"]


def _parts(data):
    cfg = train_config("quick", [f"data={data}", *TINY])
    model = cfg.model_config()
    scenes = tuple(train_scenes(open_dataset(data)))
    return cfg, functools.partial(_worker_env, cfg, model, scenes)


def _failing_factory(num_envs: int):
    raise RuntimeError(f"no env for {num_envs}")


def _same(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            if isinstance(x, dict):
                _same(x, y, f"{where}[{i}]")
            else:
                assert (x is None) == (y is None), f"{where}[{i}]"
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


def test_workers_step_as_their_shares_in_one_process(test_dataset):
    _, factory = _parts(test_dataset)
    sizes, seed = [3, 2], 7
    local = [factory(n) for n in sizes]
    seeds = [int(np.random.SeedSequence([seed, k]).generate_state(1)[0]) for k in range(2)]
    env = WorkerVectorEnv(factory, 5, workers=2)
    try:
        assert env.sizes == sizes
        obs, _ = env.reset(seed=seed)
        ref = [e.reset(seed=s)[0] for e, s in zip(local, seeds)]
        for k in obs:
            np.testing.assert_array_equal(obs[k], np.concatenate([r[k] for r in ref]), err_msg=k)
        assert obs["image"].transpose(0, 2, 3, 1).flags.c_contiguous  # the maps arrive cell-major
        rng = np.random.default_rng(0)
        ended = 0
        for t in range(80):
            a = rng.integers(0, 6, size=5)
            got = env.step(a)
            parts = [e.step(a[o:o + n]) for e, o, n in zip(local, (0, 3), sizes)]
            for k in got[0]:
                np.testing.assert_array_equal(got[0][k], np.concatenate([p[0][k] for p in parts]), err_msg=f"{t} {k}")
            for i in (1, 2, 3):
                np.testing.assert_array_equal(got[i], np.concatenate([p[i] for p in parts]))
            info = got[4]
            if "_final_obs" in info:
                ended += int(info["_final_obs"].sum())
                want = np.concatenate([p[4].get("_final_obs", np.zeros(n, bool)) for p, n in zip(parts, sizes)])
                np.testing.assert_array_equal(info["_final_obs"], want)
                for i in np.flatnonzero(want):
                    k, j = (0, i) if i < 3 else (1, i - 3)
                    _same(info["final_obs"][i], parts[k][4]["final_obs"][j], f"final_obs {i}")
                    assert info["episode_records"][i]["success"] == parts[k][4]["episode_records"][j]["success"]
                    assert info["episode_metrics"]["l"][i] == parts[k][4]["episode_metrics"]["l"][j]
            np.testing.assert_array_equal(info["active"], np.concatenate([p[4]["active"] for p in parts]))
        assert ended > 0  # episodes ended, so the merge of partial final_obs was exercised
    finally:
        env.close()
        for e in local:
            e.close()


def test_state_round_trip_continues_exactly(test_dataset):
    _, factory = _parts(test_dataset)
    env = WorkerVectorEnv(factory, 4, workers=2)
    other = WorkerVectorEnv(factory, 4, workers=2)
    try:
        env.reset(seed=1)
        rng = np.random.default_rng(1)
        for _ in range(15):
            env.step(rng.integers(0, 6, size=4))
        saved = env_state(env)  # as a checkpoint holds it: tensors
        assert isinstance(saved["workers"][0]["arrays"]["state"], torch.Tensor)
        other.reset(seed=99)
        set_env_state(other, saved)
        actions = np.random.default_rng(2).integers(0, 6, size=(20, 4))
        for a in actions:
            x, y = env.step(a), other.step(a)
            for k in x[0]:
                np.testing.assert_array_equal(x[0][k], y[0][k])
            np.testing.assert_array_equal(x[1], y[1])
        # a state of another layout is refused by name
        with pytest.raises(Exception, match="worker"):
            set_env_state(other, {"env_workers": [4], "workers": [saved["workers"][0]]})
    finally:
        env.close()
        other.close()


def test_the_clock_is_shared_and_counts_every_workers_starts(test_dataset):
    _, factory = _parts(test_dataset)
    env = WorkerVectorEnv(factory, 4, workers=2)
    try:
        env.reset(seed=0)
        start = env.training_episodes
        assert start == 4  # one episode started in each env
        env.training_episodes = 1000
        assert env.training_episodes == 1000
        rng = np.random.default_rng(3)
        ended = 0
        for _ in range(40):
            *_, info = env.step(rng.integers(0, 6, size=4))
            ended += int(info.get("_final_obs", np.zeros(4, bool)).sum())
        assert ended > 0 and env.training_episodes == 1000 + ended  # each ended episode started a new one
    finally:
        env.close()


def test_a_failing_worker_is_reported_with_its_traceback():
    with pytest.raises(WorkerError, match="no env for 2"):
        WorkerVectorEnv(_failing_factory, 4, workers=2)
    with pytest.raises(ValueError, match="env workers"):
        WorkerVectorEnv(_failing_factory, 2, workers=3)


def test_the_batched_trainer_trains_and_resumes_with_env_workers(test_dataset, tmp_path):
    opts = [f"data={test_dataset}", *TINY, "num_envs=4", "env_workers=2"]
    full = train(train_config("quick", [*opts, "total_steps=160", "ckpt_interval=80"]), tmp_path / "full")
    assert full["steps"] == 160
    train(train_config("quick", [*opts, "total_steps=80"]), tmp_path / "cut")
    resumed = train(train_config("quick", [*opts, "total_steps=160"]), tmp_path / "cut", resume=True,
                    changed={"total_steps": 160})
    assert resumed["param_digest"] == full["param_digest"]  # the workers' episodes resume exactly too
    with pytest.raises(Exception, match="env_workers"):
        train_config("quick", [f"data={test_dataset}", "trainer=a3c", "env_workers=2"])


def test_without_copies_the_observations_are_the_shared_buffers(test_dataset):
    """copy=False hands out views of the shared memory (for a GPU consumer): the next step overwrites them."""
    _, factory = _parts(test_dataset)
    env = WorkerVectorEnv(factory, 4, workers=2, copy=False)
    try:
        first, _ = env.reset(seed=3)
        kept = {k: v.copy() for k, v in first.items()}
        second = env.step(np.full(4, 1))[0]  # RotateLeft: every env sees another view
        assert all(np.shares_memory(first[k], second[k]) for k in first)
        assert not np.array_equal(kept["pose"], second["pose"])  # the buffers now hold the new step
    finally:
        env.close()


def test_the_train_bench_runs_with_env_workers(test_dataset):
    """`mtnav bench train ... env_workers=K` (what benchmarks/gpu_check.sh runs on a GPU) measures a rate."""
    from mtnav.bench.train import bench_batched

    out = bench_batched(str(test_dataset), 0.5, [*TINY, "num_envs=4", "env_workers=2", "compile=off"], "quick")
    assert out["batched_steps_per_s"] > 0 and out["num_envs"] == 4 and out["scenes_loaded"] > 0
