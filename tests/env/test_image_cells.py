"""Maps as cells (issue #12): the env's factored maps equal its dense maps, and a model reading them computes the
same outputs and gradients as on the dense maps, through the rollout's deferred tape and through a replay."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch

from mtnav.constants import TARGET_CLASSES
from mtnav.env.scenes import SceneProvider
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.models.policy import build_policy
from mtnav.offline.compact import CompactStore
from mtnav.offline.manifest import Manifest, write_manifest
from mtnav.offline.reader import FEATURE_TABLES_FILE, OfflineDataset
from mtnav.offline.writer import dense_from_store, write_scene
from mtnav.perception.features import scene_salt
from mtnav.speed.cell_tape import CellTape
from mtnav.thinking.cells import CELLS, CellInput, cell_key
from mtnav.config.train_presets import train_config
from mtnav.train.envs import open_dataset, train_scenes
from mtnav.train.run import train
from offline_support import compact_for, small_scene, tables



def _envs(data, n=6, model=()):
    """The same training envs twice, dense and as cells, for the model of options ``model``."""
    from mtnav.train.envs import _local_train_env

    cfg = train_config("quick", [f"data={data}", *model])
    ds = open_dataset(cfg.data)
    scenes = train_scenes(ds, 0, 1)
    return cfg, *(_local_train_env(ds, cfg, cfg.model_config(), n, scenes, cells) for cells in (False, True))


def _as_dense(table: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The (B, 512, 7, 7) maps that cells (B, 49) of ``table`` stand for (computed here, not by the env)."""
    return np.stack([table[c].T.reshape(512, 7, 7) for c in cells])


def test_the_cells_are_the_dense_maps_step_for_step(test_dataset):
    _, dense, cells = _envs(test_dataset)
    a, _ = dense.reset(seed=5)
    b, _ = cells.reset(seed=5)
    assert "image" not in b and b[CELLS].dtype == np.int64 and b[CELLS].shape == (6, 49)
    assert cells.image_table.shape[1] == 512 and not cells.image_table[-1].any()  # the blank row is zeros
    rng = np.random.default_rng(1)
    for t in range(60):  # random actions: Done ends episodes, so autoresets are covered
        np.testing.assert_array_equal(_as_dense(cells.image_table, b[CELLS]), a["image"], err_msg=f"step {t}")
        assert all(np.array_equal(a[k], b[k]) for k in a if k != "image")
        act = rng.integers(0, 6, 6)
        a, ra, ta, _, ia = dense.step(act)
        b, rb, tb, _, ib = cells.step(act)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
    # a checkpoint written in one form resumes in the other: the env gives its current maps either way
    np.testing.assert_array_equal(_as_dense(cells.image_table, cells.current_image(cells=True)),
                                  cells.current_image(cells=False))
    np.testing.assert_array_equal(cells.current_image(cells=False), a["image"])
    with pytest.raises(AttributeError, match="cells=True"):
        dense.image_table


def test_an_inactive_env_points_at_the_zero_row(test_dataset):
    """Evaluation envs left without an episode give a blank map: dense zeros, or the table's zero row."""
    from mtnav.config.task import TaskConfig
    from mtnav.evaluation.runner import load_eval_episodes

    ds = OfflineDataset(test_dataset)
    provider = SceneProvider(ds)
    episodes = load_eval_episodes(ds, provider, "val", 1)[0][:2]
    cfg = TaskConfig(mode="eval")
    dense = VectorObjectNavEnv(provider, 3, config=cfg, episodes=episodes)
    cells = VectorObjectNavEnv(provider, 3, config=cfg, episodes=episodes, cells=True)
    a, _ = dense.reset()
    b, _ = cells.reset()
    assert not a["image"][2].any()
    assert (b[CELLS][2] == len(cells.image_table) - 1).all()
    np.testing.assert_array_equal(_as_dense(cells.image_table, b[CELLS]), a["image"])


def test_cells_need_compact_scenes(tmp_path):
    t = tables()
    scene = small_scene("FloorPlan1")
    dense = dense_from_store(CompactStore(compact_for(scene), t, scene_salt("FloorPlan1")))
    t.save(tmp_path / FEATURE_TABLES_FILE)
    write_scene(tmp_path / "FloorPlan1", scene, dense=dense)
    write_manifest(tmp_path, Manifest(source="thor", seed=t.seed, scenes={"FloorPlan1": "kitchen"}, features="dense",
                                      noise=t.noise.to_dict(), build={"by": "test"}))  # the tables' own
    provider = SceneProvider(OfflineDataset(tmp_path))
    with pytest.raises(ValueError, match="cells=True needs compact scenes"):
        VectorObjectNavEnv(provider, 2, train_scenes=["FloorPlan1"], cells=True)
    assert not VectorObjectNavEnv(provider, 2, train_scenes=["FloorPlan1"], cells=None).cells  # auto: dense


def _grads(model) -> dict[str, torch.Tensor]:
    return {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}


@pytest.mark.parametrize("preset", ["mt", "doa", "mt_zs"])
def test_a_model_reads_cells_as_it_reads_maps(test_dataset, preset, tmp_path):
    """Logits, values and every parameter's gradient over a 3-step rollout: dense maps against cells, read through
    the deferred tape (a kept rollout graph) and directly (a replay). Tolerance: float rounding (rtol 1e-4)."""
    model = [f"model={preset}", "size=small"]
    if preset == "mt_zs":
        path = tmp_path / "emb.h5"
        rng = np.random.default_rng(0)
        with h5py.File(path, "w") as f:
            for c in TARGET_CLASSES:
                f[c] = rng.normal(size=6).astype(np.float32)
        model += [f"embeddings={path}", "embedding_dim=6"]
    cfg, dense_env, cells_env = _envs(test_dataset, n=4, model=model)
    model_cfg = cfg.model_config()
    torch.manual_seed(0)
    model = build_policy(model_cfg).eval()  # no dropout: the three passes must see the same masks
    keys = list(model.required_inputs)
    a, _ = dense_env.reset(seed=2)
    b, _ = cells_env.reset(seed=2)
    steps_dense, steps_cells = [], []
    rng = np.random.default_rng(3)
    for _ in range(3):
        steps_dense.append({k: torch.from_numpy(np.ascontiguousarray(a[k])) for k in keys})
        steps_cells.append({k: torch.from_numpy(b[k].copy()) for k in (CELLS if k == "image" else k for k in keys)})
        act = rng.integers(0, 5, 4)  # no Done: the rollout stays in its episodes
        a = dense_env.step(act)[0]
        b = cells_env.step(act)[0]
    table = torch.from_numpy(np.array(cells_env.image_table))

    def run(obs_list, tape_mode):
        model.zero_grad(set_to_none=True)
        hidden = model.initial_state(4)
        total, outs = 0.0, []
        tape = CellTape(model.cell_inputs(table), defer=tape_mode == "defer") if tape_mode else None
        for obs in obs_list:
            obs = dict(obs)
            if tape is not None:
                obs.update(tape.observe(obs[CELLS]))
            logits, value, hidden, _ = model(obs, hidden)
            outs.append(torch.cat((logits, value[:, None]), 1).detach())
            total = total + (logits.square().sum() + value.sum())
        total.backward()
        if tape is not None:
            tape.backward()
        return torch.cat(outs), _grads(model)

    ref, ref_grads = run(steps_dense, None)
    for mode in ("defer", "direct"):
        out, grads = run(steps_cells, mode)
        torch.testing.assert_close(out, ref, rtol=1e-4, atol=1e-5)
        assert grads.keys() == ref_grads.keys()
        for name in ref_grads:
            torch.testing.assert_close(grads[name], ref_grads[name], rtol=1e-4, atol=1e-6, msg=f"{mode}: {name}")


def test_training_on_cells_follows_training_on_maps(test_dataset):
    """Two updates of the quick preset with and without cells: the weights agree to float rounding, and a run
    resumed in the other form continues (its checkpoint's last observation is converted)."""
    opts = [f"data={test_dataset}", "rollout=5", "num_envs=4", "progress=false", "threads=1", "compile=off",
            "val_episodes=2", "val_envs=4", "total_steps=40"]
    from mtnav.train.batched import BatchedTrainer

    trainers = {}
    for mode in ("off", "on"):
        tr = BatchedTrainer(train_config("quick", [*opts, f"image_cells={mode}"]))
        assert tr.cells == (mode == "on")
        for _ in range(2):
            tr.collect()
            tr.update()
        trainers[mode] = tr
    for (name, p), q in zip(trainers["off"].policy.named_parameters(), trainers["on"].policy.parameters()):
        torch.testing.assert_close(q, p, rtol=1e-4, atol=1e-5, msg=name)


@pytest.mark.slow
def test_a_run_resumes_in_the_other_form(test_dataset, tmp_path):
    opts = [f"data={test_dataset}", "rollout=5", "num_envs=4", "progress=false", "threads=1", "compile=off",
            "val_episodes=2", "val_envs=4"]
    train(train_config("quick", [*opts, "total_steps=20", "image_cells=off"]), tmp_path / "run")
    out = train(train_config("quick", [*opts, "total_steps=40", "image_cells=on"]), tmp_path / "run", resume=True,
                changed={"total_steps": 40, "image_cells": "on"})
    assert out["steps"] == 40
    with pytest.raises(Exception, match="image_cells"):
        train_config("quick", [*opts, "total_steps=40", "image_cells=maybe"])


@pytest.mark.parametrize("pooled", [False, True])
def test_the_deferred_tape_gives_the_direct_gradient(pooled):
    """A table projected by a weight, read by 3 steps (rows, or their mean): the weight's gradient through the
    tape's one deferred backward equals autograd's through every step, and both equal a hand-written sum."""
    g = torch.Generator().manual_seed(0)
    table = torch.randn(10, 5, generator=g)
    weight = torch.randn(3, 5, generator=g, requires_grad=True)
    cells = [torch.randint(0, 10, (2, 49), generator=g) for _ in range(3)]
    coef = [torch.randn(2, 3, generator=g) if pooled else torch.randn(2, 49, 3, generator=g) for _ in range(3)]

    def grad(defer: bool) -> torch.Tensor:
        weight.grad = None
        tape = CellTape({"x": CellInput(table @ weight.t(), pooled=pooled)}, defer=defer)
        loss = sum((tape.observe(c)[cell_key("x")] * k).sum() for c, k in zip(cells, coef))
        loss.backward()
        tape.backward()
        return weight.grad.clone()

    # by hand: d/dW of sum_k coef_k . read_k(table W^T); a cell's row is table[cell] W^T, a mean divides by 49
    expected = torch.zeros(3, 5)
    for c, k in zip(cells, coef):
        for b in range(2):
            for j in range(49):
                up = k[b] / 49 if pooled else k[b, j]
                expected += torch.outer(up, table[c[b, j]])
    torch.testing.assert_close(grad(defer=False), expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(grad(defer=True), expected, rtol=1e-5, atol=1e-5)


@pytest.mark.slow
def test_evaluation_on_cells_scores_as_on_maps(test_dataset):
    """A policy agent evaluated on 12 val episodes: with the maps as cells (what `mtnav eval` and validation use
    on compact data) every episode's actions and metrics are those of the dense run."""
    from mtnav.config.task import TaskConfig
    from mtnav.evaluation.policy_agent import PolicyAgent
    from mtnav.evaluation.runner import load_eval_episodes, run_episodes, use_cells
    from mtnav.config.model_presets import preset_config

    ds = OfflineDataset(test_dataset)
    provider = SceneProvider(ds)
    specs = load_eval_episodes(ds, provider, "val")[0][:12]
    torch.manual_seed(4)
    model = build_policy(preset_config("small"))
    runs = []
    for cells in (False, True):
        env = VectorObjectNavEnv(provider, 4, config=TaskConfig(mode="eval"), episodes=specs)
        agent = PolicyAgent(model, env.num_envs)
        if cells:  # the env starts dense; the runner switches it for an agent that reads cells
            assert use_cells(env, agent) and env.cells
        runs.append(run_episodes(env, agent, record=True))
    dense, factored = runs
    assert len(dense) == len(factored) == 12
    for a, b in zip(dense, factored):
        assert a["steps"]["actions"] == b["steps"]["actions"]
        assert (a["success"], a["ep_length"], a["spl"]) == (b["success"], b["ep_length"], b["spl"])
