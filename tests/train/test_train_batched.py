"""The batched trainer on the 4-scene dataset: it learns something, resumes exactly, refuses bad checkpoints."""

from __future__ import annotations

import re

import pytest
import torch

from mtnav.models.checkpoint import CheckpointError, load_checkpoint
from mtnav.train.batched import BatchedTrainer
from mtnav.train.common import TrainingError
from mtnav.config.train_presets import train_config
from mtnav.train.run import train
from mtnav.train.state import checkpoint_files, load_train_state

TINY = ["num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1",
        "lstm_hidden=32", "fusion_channels=4"]


def _cfg(data, *items):
    return train_config("quick", [f"data={data}", *TINY, *items])


def _params(model):
    return torch.cat([p.detach().flatten() for p in model.parameters()]).clone()


@pytest.mark.parametrize("trainer", ["a2c", "ppo"])
def test_a_few_hundred_steps_change_the_parameters(test_dataset, trainer):
    t = BatchedTrainer(_cfg(test_dataset, f"trainer={trainer}", "total_steps=320", "ppo_minibatches=2"))
    before = _params(t.policy)
    losses = []
    for _ in range(4):
        t.collect()
        losses.append(t.update())
    assert all(torch.isfinite(torch.tensor(list(d.values()))).all() for d in losses)
    assert not torch.equal(before, _params(t.policy))
    assert t.storage.dones.sum() > 0  # episodes ended inside rollouts: the masks were exercised
    assert torch.equal(t.storage.masks[1:], 1 - t.storage.dones[:-1])  # an ended episode resets the LSTM


@pytest.mark.slow
def test_run_folder_and_resume_equal_uninterrupted(test_dataset, tmp_path):
    full = train(_cfg(test_dataset, "total_steps=480", "ckpt_interval=240"), tmp_path / "full")
    for sub in ("checkpoints", "tb", "metrics", "config.yaml"):
        assert (tmp_path / "full" / sub).exists()
    assert any((tmp_path / "full" / "tb").iterdir())
    assert (tmp_path / "full" / "checkpoints" / "best.pt").is_file()
    assert [s for s, _ in checkpoint_files(tmp_path / "full" / "checkpoints")] == [240, 480]
    train(_cfg(test_dataset, "total_steps=240"), tmp_path / "cut")
    resumed = train(_cfg(test_dataset, "total_steps=480"), tmp_path / "cut", resume=True,
                    changed={"total_steps": 480})
    assert resumed["steps"] == full["steps"] == 480 and resumed["episodes"] == full["episodes"]
    a, _ = load_checkpoint(full["checkpoint"])
    b, _ = load_checkpoint(resumed["checkpoint"])
    for (name, x), y in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(x, y), name
    opt_a = load_train_state(full["checkpoint"])["extra"]["optimizer"]["state"]
    opt_b = load_train_state(resumed["checkpoint"])["extra"]["optimizer"]["state"]
    assert all(torch.equal(opt_a[k]["exp_avg"], opt_b[k]["exp_avg"]) for k in opt_a)


def test_truncated_checkpoint_is_refused_by_name(test_dataset, tmp_path):
    result = train(_cfg(test_dataset, "total_steps=80"), tmp_path / "run")
    path = result["checkpoint"]
    data = open(path, "rb").read()
    with open(path, "wb") as f:
        f.write(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"ckpt-000000000080\.pt"):
        train(_cfg(test_dataset, "total_steps=160"), tmp_path / "run", resume=True)


def test_nan_loss_stops_without_writing_a_checkpoint(test_dataset, tmp_path, monkeypatch):
    import mtnav.train.algos.a2c as a2c

    original = a2c.a2c_loss

    def broken(*args, **kwargs):
        parts = original(*args, **kwargs)
        parts.total = parts.total * float("nan")
        return parts

    monkeypatch.setattr(a2c, "a2c_loss", broken)
    with pytest.raises(TrainingError, match="non-finite loss.*without writing a checkpoint"):
        train(_cfg(test_dataset, "total_steps=160"), tmp_path / "nan")
    assert checkpoint_files(tmp_path / "nan" / "checkpoints") == []


@pytest.mark.parametrize("layers", [1, 2])
def test_a2c_gradient_is_the_same_with_the_input_tape(test_dataset, monkeypatch, layers):
    """The kept-graph A2C batches the LSTM's first-layer backward over the rollout, and defers every other LSTM
    weight's gradient (W_hh of each layer, W_ih of the second) to one matmul; the gradient must not change."""
    import mtnav.speed.path as path
    from mtnav.speed.lstm_tape import InputTape

    def grads(tape_on: bool) -> list[torch.Tensor]:
        if not tape_on:
            monkeypatch.setattr(path, "InputTape", lambda cell: None)
        t = BatchedTrainer(_cfg(test_dataset, "trainer=a2c", "total_steps=80", "dropout=0.3",
                                f"lstm_layers={layers}"))
        out = []
        for _ in range(2):  # the second rollout starts from a nonzero hidden state: its first step counts too
            t.collect()
            assert any(isinstance(d, InputTape) for d in t.speed._deferred) == tape_on
            t.update()
            assert t.policy.lstm.tape is None and t.speed._deferred == []
            out.append([p.grad.clone() for p in t.policy.parameters()])
        return out

    taped = grads(True)
    plain = grads(False)
    for a_step, b_step in zip(taped, plain):
        assert all(torch.allclose(a, b, rtol=1e-4, atol=1e-6) for a, b in zip(a_step, b_step))


def test_bf16_autocast_follows_the_fp32_gradient(test_dataset):
    """precision=bf16 runs the matmuls in bfloat16 (the taped LSTM input projection included); the weights stay
    float32 and the gradient points where the float32 one does."""
    def grads(precision: str) -> torch.Tensor:
        t = BatchedTrainer(_cfg(test_dataset, "trainer=a2c", "total_steps=80", f"precision={precision}"))
        assert t.bf16 == (precision == "bf16")
        t.collect()
        t.update()
        assert all(p.dtype == torch.float32 and p.grad.dtype == torch.float32 for p in t.policy.parameters())
        return torch.cat([p.grad.flatten() for p in t.policy.parameters()])

    g32, g16 = grads("fp32"), grads("bf16")
    assert torch.isfinite(g16).all() and not torch.equal(g32, g16)
    assert torch.nn.functional.cosine_similarity(g32, g16, dim=0) > 0.95


def test_precision_option_is_checked(test_dataset):
    from mtnav.config.train import TrainConfigError

    with pytest.raises(TrainConfigError, match="'precision' is 'fp8'"):
        _cfg(test_dataset, "precision=fp8")
    with pytest.raises(TrainConfigError, match="precision=bf16' is for the batched trainers"):
        _cfg(test_dataset, "trainer=a3c", "precision=bf16")
    assert train_config("paper").precision == "auto" and train_config("paper").num_envs == 32


def _steps(path):
    import json

    return [json.loads(line)["step"] for line in path.read_text().splitlines()]


@pytest.mark.slow
def test_resume_cuts_the_logs_back_to_the_checkpoint(test_dataset, tmp_path):
    """Killed after logging past its last checkpoint, a resumed run logged those steps again: each step once."""
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "total_steps=320", "ckpt_interval=160", "keep_last=10", "val_interval=160")
    train(cfg, run)
    assert _steps(run / "metrics" / "train.jsonl") == [80, 160, 240, 320]
    (run / "checkpoints" / "ckpt-000000000320.pt").unlink()  # as if killed before the last checkpoint
    with open(run / "metrics" / "train.jsonl", "a") as f:
        f.write('{"step": 400, "fps"')  # and in the middle of a line
    train(cfg, run, resume=True)
    assert _steps(run / "metrics" / "train.jsonl") == [80, 160, 240, 320]
    assert _steps(run / "metrics" / "val.jsonl") == [160, 320]


@pytest.mark.slow
def test_resume_falls_back_to_the_newest_intact_checkpoint(test_dataset, tmp_path, notices):
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "total_steps=320", "ckpt_interval=160", "keep_last=10")
    full = train(cfg, run)
    last = run / "checkpoints" / "ckpt-000000000320.pt"
    data = last.read_bytes()
    last.write_bytes(data[: len(data) // 3])
    (run / "checkpoints" / ".ckpt-000000000320.pt.ab12cd34.tmp").write_bytes(data[:100])  # a killed write
    resumed = train(cfg, run, resume=True)
    assert re.search(r"ckpt-000000000320\.pt: unreadable .*resuming from ckpt-000000000160", notices.text())
    assert resumed["steps"] == 320 and resumed["param_digest"] == full["param_digest"]  # CPU resume is exact
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert names == ["best.pt", "ckpt-000000000160.pt", "ckpt-000000000320.pt", "ckpt-000000000320.pt.broken"]
    assert _steps(run / "metrics" / "train.jsonl") == [80, 160, 240, 320]


def test_the_fused_adam_step_equals_the_plain_one(test_dataset):
    """The batched trainer's Adam is fused (one kernel a parameter); its update is the plain Adam's to rounding."""
    t = BatchedTrainer(_cfg(test_dataset, "total_steps=160", "amsgrad=true"))
    assert t.optimizer.param_groups[0]["fused"]
    params = list(t.policy.parameters())
    twin = [p.detach().clone().requires_grad_(True) for p in params]
    plain = torch.optim.Adam(twin, lr=t.cfg.lr, eps=t.cfg.adam_eps, amsgrad=True)
    for _ in range(3):
        t.collect()
        t.update()
        for q, p in zip(twin, params):
            q.grad = None if p.grad is None else p.grad.clone()  # the (clipped) gradient the trainer applied
        plain.step()
        for q, p in zip(twin, params):
            torch.testing.assert_close(q.detach(), p.detach(), rtol=1e-5, atol=1e-6)
            with torch.no_grad():
                q.copy_(p)  # the next update starts both from the same weights


def _train_rows(run):
    """The rows of ``metrics/train.jsonl`` without their wall-clock field (``fps``: the one that may differ)."""
    import json

    rows = [json.loads(line) for line in (run / "metrics" / "train.jsonl").read_text().splitlines()]
    assert all("fps" in r for r in rows)
    return [{k: v for k, v in r.items() if k != "fps"} for r in rows]


@pytest.mark.slow
def test_a_resumed_run_logs_the_rows_of_the_uninterrupted_one(test_dataset, tmp_path):
    """The episode window behind the logged curves is in the checkpoint: stopped at step 240 (or killed just after
    its checkpoint there) and resumed, a run logs every later ``train.jsonl`` row as the uninterrupted run did,
    floats exactly (CPU, one thread). Without the window a resumed run's success, SPL, ... restart from nothing."""
    import shutil

    full = tmp_path / "full"
    train(_cfg(test_dataset, "total_steps=480", "ckpt_interval=240", "keep_last=10"), full)
    expected = _train_rows(full)
    assert [r["step"] for r in expected] == list(range(80, 481, 80))
    assert expected[2]["episodes"] > 0 and "success" in expected[2]  # episodes had ended before the checkpoint

    stopped = tmp_path / "stopped"
    train(_cfg(test_dataset, "total_steps=240"), stopped)
    train(_cfg(test_dataset, "total_steps=480"), stopped, resume=True, changed={"total_steps": 480})
    assert _train_rows(stopped) == expected

    killed = tmp_path / "killed"  # the uninterrupted run as if killed right after its checkpoint at 240
    shutil.copytree(full, killed)
    (killed / "checkpoints" / "ckpt-000000000480.pt").unlink()
    train(_cfg(test_dataset, "total_steps=480", "ckpt_interval=240", "keep_last=10"), killed, resume=True)
    assert _train_rows(killed) == expected


@pytest.mark.slow
def test_a_window_left_to_the_run_closes_at_its_share_of_the_steps(test_dataset, tmp_path, monkeypatch):
    """rma_episodes=0: R_MA is paid in the episodes started before 1/15 of the run's steps (100 of 1,500)."""
    cfg = _cfg(test_dataset, "total_steps=1500", "rma_episodes=0")
    t = BatchedTrainer(cfg, tmp_path / "run")
    assert t.rma.open and t.rma.close_step == 100
    assert t.env.config.rewards.meta_ability_episodes is None  # open: every episode earns R_MA until it closes
    closed_at = []
    close = BatchedTrainer.close_rma
    monkeypatch.setattr(BatchedTrainer, "close_rma",
                        lambda self, w: (closed_at.append((self.steps, self.started, w.episodes)), close(self, w)))
    summary = t.train()
    assert closed_at[0][0] == 160  # the first update past step 100 (8 envs x 10 steps an update)
    assert closed_at[0][2] == closed_at[0][1] and 0 < t.rma.episodes < t.started
    assert not t.rma.open and t.env.config.rewards.meta_ability_episodes == t.rma.episodes
    counters = load_train_state(summary["checkpoint"])["extra"]["counters"]
    assert counters["rma_window"] == t.rma.episodes  # a resumed run keeps the window it closed


def test_the_paper_preset_pays_rma_in_the_first_fifteenth_of_its_episodes():
    from mtnav.train.envs import rma_window

    paper = train_config("paper")
    assert rma_window(paper, paper.model_config()).episodes == 200_000  # the paper's C of its 3M episodes
    quick = train_config("quick")
    assert rma_window(quick, quick.model_config()).close_step == round(2_000_000 / 15)
    fixed = train_config("quick", ["rma_episodes=500"])
    assert rma_window(fixed, fixed.model_config()).episodes == 500
    assert rma_window(quick, quick.model_config().replace(rma="all")).episodes is None
    assert quick.model_config().dropout == 0.3  # the model's (the paper's) dropout in every preset
