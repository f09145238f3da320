"""The compiled policy step (``compile=on``) trains the same gradients as the eager one, and falls back when it fails."""

from __future__ import annotations

import pytest

import torch

from mtnav.speed.lstm_tape import InputTape
from mtnav.train.batched import BatchedTrainer
from mtnav.speed.compile import AUTO_MIN_STEPS, PolicyStep, compile_clock, wants_compile
from mtnav.config.train_presets import train_config

TINY = ["num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1",
        "lstm_hidden=32", "fusion_channels=4", "total_steps=80", "dropout=0"]


def _one_update(data, compile_mode: str) -> tuple[BatchedTrainer, torch.Tensor, dict]:
    torch._dynamo.reset()
    t = BatchedTrainer(train_config("quick", [f"data={data}", *TINY, f"compile={compile_mode}"]))
    t.collect()
    losses = t.update()
    return t, torch.cat([p.grad.flatten() for p in t.policy.parameters()]), losses


@pytest.mark.slow
def test_compiled_step_gives_the_eager_gradient(test_dataset):
    """Same seed, same rollout: the actions, the losses and the gradient agree (to float reassociation: 1e-4)."""
    eager, g_eager, l_eager = _one_update(test_dataset, "off")
    compiled, g_comp, l_comp = _one_update(test_dataset, "on")
    assert not eager.speed.compiled and compiled.speed.compiled
    assert compiled.policy.lstm.tape is None
    assert not any(isinstance(t, InputTape) for t in compiled.speed._deferred)  # a compiled graph is differentiated whole
    assert torch.equal(eager.storage.actions, compiled.storage.actions)  # the same trajectory was sampled
    assert abs(l_eager["loss"] - l_comp["loss"]) <= 1e-4 * max(1.0, abs(l_eager["loss"]))
    assert torch.allclose(g_eager, g_comp, rtol=1e-3, atol=1e-5)
    assert torch.nn.functional.cosine_similarity(g_eager, g_comp, dim=0) > 0.9999


def test_one_process_compiles_one_model_after_another():
    """A report's job worker trains many models in one process: each must still get a compiled step (Dynamo's
    per-code-object cache would otherwise hit its recompile limit; the limit is lowered here to show it at once)."""
    from mtnav.models.observation import dummy_observation
    from mtnav.models.policy import build_policy
    from mtnav.config.model_presets import preset_config

    obs = dummy_observation(2)
    # torch's own patch, not pytest's monkeypatch: its undo deletes a config entry it did not find in the module's
    # __dict__, and every later torch.compile in this pytest worker then failed (and fell back to eager)
    with torch.no_grad(), torch._dynamo.config.patch(recompile_limit=1):
        for hidden in (8, 12):
            policy = build_policy(preset_config("baseline", ["size=small", f"lstm_hidden={hidden}"])).eval()
            step = PolicyStep(policy, compiled=True)
            clock = compile_clock()
            count, seconds = clock.count, clock.seconds
            logits, _, _ = step(obs, policy.initial_state(2), torch.ones(2))
            assert step.compiled, hidden
            # each compile is timed, the second too (the reset before it dropped torch's compile callbacks)
            assert clock.count > count and clock.seconds > seconds, hidden
            want, _, _, _ = policy(obs, policy.initial_state(2), torch.ones(2))
            assert torch.allclose(logits, want, atol=1e-5)


def test_a_failed_compile_falls_back_to_eager(monkeypatch):
    """A compiler that fails (no C++ compiler, an unsupported op) costs speed, never the run."""
    from mtnav.models.observation import dummy_observation
    from mtnav.models.policy import build_policy
    from mtnav.config.model_presets import preset_config

    def broken(fn, **kwargs):
        def run(*args):
            raise RuntimeError("no C++ compiler")
        return run

    monkeypatch.setattr(torch, "compile", broken)
    policy = build_policy(preset_config("small", ["lstm_hidden=16"])).eval()
    step = PolicyStep(policy, compiled=True)
    obs, hidden = dummy_observation(3), policy.initial_state(3)
    logits, value, _ = step(obs, hidden, torch.ones(3))
    assert not step.compiled
    want, want_value, _, _ = policy(obs, hidden, torch.ones(3))
    assert torch.equal(logits, want) and torch.equal(value, want_value)


def test_auto_compiles_long_runs_only():
    cpu = torch.device("cpu")
    assert wants_compile("auto", AUTO_MIN_STEPS, cpu) and wants_compile("auto", 0, cpu)  # 0: episode-capped
    assert not wants_compile("auto", AUTO_MIN_STEPS - 1, cpu)
    assert wants_compile("on", 10, cpu) and not wants_compile("off", 10**9, cpu)
    assert not wants_compile("auto", 0, cpu, bf16=True)  # compiled bf16 autocast was slower on a CPU
    assert wants_compile("on", 0, cpu, bf16=True)
    assert not wants_compile("auto", 0, cpu, dropout=True)  # dropout's eager random stream splits the graph
    assert wants_compile("on", 0, cpu, dropout=True)


def test_threads_zero_starts_from_the_free_cores_and_keeps_deciding(test_dataset, monkeypatch):
    """threads=0: the trainer starts with the cores other processes leave free and hands the rest to the governor."""
    import mtnav.speed.hardware as hardware

    before = torch.get_num_threads()
    monkeypatch.setattr(hardware, "free_cores", lambda cores: 1)  # another process keeps the other core busy
    try:
        t = BatchedTrainer(train_config("quick", [f"data={test_dataset}", *[o for o in TINY if o != "threads=1"],
                                                  "threads=0"]))
        assert torch.get_num_threads() == 1 and t.governor is not None and t.governor.threads == 1
        assert t.governor.max_threads == hardware.default_threads(1)
        fixed = BatchedTrainer(train_config("quick", [f"data={test_dataset}", *TINY]))
        assert fixed.governor is None and torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


@pytest.mark.slow
def test_a_compiled_run_reports_its_compile_time(test_dataset, tmp_path):
    """A fresh machine spends minutes of its first update compiling: the run says so, in its log and its summary.
    (The log is read at the ``mtnav`` logger itself: once a command line has run in the process, that logger no
    longer propagates to the root, where pytest's caplog listens.)"""
    import json

    from mtnav.testing.logs import captured_log
    from mtnav.train.cli import compile_note
    from mtnav.train.run import train

    torch._dynamo.reset()
    cfg = train_config("quick", [f"data={test_dataset}", *TINY, "compile=on"])  # total_steps=80: one update
    with captured_log() as lines:
        result = train(cfg, tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "metrics" / "summary.json").read_text())
    assert result["compiled"] and summary["compile_s"] == result["compile_s"] > 0
    said = [line for line in lines if line.startswith("torch.compile: ")]
    assert len(said) == 1 and "compiling the policy step in update 1 " in said[0]
    assert compile_note(result) == f" (of which {result['compile_s']:.0f} s compiling the policy step)"
    eager = train(train_config("quick", [f"data={test_dataset}", *TINY, "compile=off"]), write=False)
    assert eager["compile_s"] == 0.0 and compile_note(eager) == ""
