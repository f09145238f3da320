"""The batched trainer on the 4-scene dataset: it learns something, resumes exactly, refuses bad checkpoints."""

from __future__ import annotations

import pytest
import torch

from mtnav.models.checkpoint import CheckpointError, load_checkpoint
from mtnav.train.batched import BatchedTrainer
from mtnav.train.common import TrainingError
from mtnav.train.config import train_config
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
    import mtnav.train.batched as batched

    original = batched.a2c_loss

    def broken(*args, **kwargs):
        parts = original(*args, **kwargs)
        parts.total = parts.total * float("nan")
        return parts

    monkeypatch.setattr(batched, "a2c_loss", broken)
    with pytest.raises(TrainingError, match="non-finite loss.*without writing a checkpoint"):
        train(_cfg(test_dataset, "total_steps=160"), tmp_path / "nan")
    assert checkpoint_files(tmp_path / "nan" / "checkpoints") == []


@pytest.mark.parametrize("layers", [1, 2])
def test_a2c_gradient_is_the_same_with_the_input_tape(test_dataset, monkeypatch, layers):
    """The kept-graph A2C batches the LSTM's first-layer backward over the rollout, and defers every other LSTM
    weight's gradient (W_hh of each layer, W_ih of the second) to one matmul; the gradient must not change."""
    import mtnav.train.batched as batched

    def grads(tape_on: bool) -> list[torch.Tensor]:
        if not tape_on:
            monkeypatch.setattr(batched, "InputTape", lambda cell: None)
        t = BatchedTrainer(_cfg(test_dataset, "trainer=a2c", "total_steps=80", "dropout=0.3",
                                f"lstm_layers={layers}"))
        out = []
        for _ in range(2):  # the second rollout starts from a nonzero hidden state: its first step counts too
            t.collect()
            assert (t._tape is not None) == tape_on
            t.update()
            assert t.policy.lstm.tape is None and t._tape is None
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
    from mtnav.train.config import TrainConfigError

    with pytest.raises(TrainConfigError, match="'precision' is 'fp8'"):
        _cfg(test_dataset, "precision=fp8")
    with pytest.raises(TrainConfigError, match="precision=bf16' is for the batched trainers"):
        _cfg(test_dataset, "trainer=a3c", "precision=bf16")
    assert train_config("paper").precision == "auto" and train_config("paper").num_envs == 32


def _steps(path):
    import json

    return [json.loads(line)["step"] for line in path.read_text().splitlines()]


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


def test_resume_falls_back_to_the_newest_intact_checkpoint(test_dataset, tmp_path):
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "total_steps=320", "ckpt_interval=160", "keep_last=10")
    full = train(cfg, run)
    last = run / "checkpoints" / "ckpt-000000000320.pt"
    data = last.read_bytes()
    last.write_bytes(data[: len(data) // 3])
    (run / "checkpoints" / ".ckpt-000000000320.pt.ab12cd34.tmp").write_bytes(data[:100])  # a killed write
    with pytest.warns(UserWarning, match=r"ckpt-000000000320\.pt: unreadable .*resuming from ckpt-000000000160"):
        resumed = train(cfg, run, resume=True)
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
