"""The seam: ``speed=plain`` (eager, float32, dense maps, autograd step by step) and ``speed=fast`` (the LSTM and
cell tapes, the maps as cells) train the same update. Tolerance: rtol 1e-4, atol 1e-5 on the weights after two
updates, the float reassociation of summing a rollout's gradients in another order (the compiled step is checked
against the eager one in test_speed_compile.py)."""

from __future__ import annotations

import pytest
import torch

from mtnav.speed.cell_tape import CellTape
from mtnav.speed.lstm_tape import InputTape
from mtnav.train.batched import BatchedTrainer
from mtnav.config.train import TrainConfigError
from mtnav.config.train_presets import train_config

TINY = ["rollout=5", "num_envs=4", "progress=false", "threads=1", "compile=off", "val_episodes=2", "val_envs=4",
        "total_steps=40"]


def _options(trainer: str) -> list[str]:
    # PPO replays its rollout with fresh dropout masks, drawn in the memory order of each path's maps (a stored dense
    # map is channels-first, cells give channels-last): the paths then agree in distribution, not draw for draw, so
    # PPO is compared without dropout. A2C differentiates the rollout's own passes, masks included.
    return [*TINY, f"trainer={trainer}", *(["dropout=0"] if trainer == "ppo" else [])]


def _trained(data, trainer: str, speed: str, updates: int = 2) -> BatchedTrainer:
    extra = ["image_cells=on"] if speed == "fast" else []
    t = BatchedTrainer(train_config("quick", [f"data={data}", *_options(trainer), f"speed={speed}", *extra]))
    for _ in range(updates):
        t.collect()
        deferred = list(t.speed._deferred)
        t.update()
        if speed == "plain":
            assert deferred == [] and not t.cells and not t.speed.compiled
        elif trainer == "a2c":  # a kept graph defers the LSTM's and the cells' weight gradients
            assert {type(d) for d in deferred} == {InputTape, CellTape} and t.cells
    return t


@pytest.mark.parametrize("trainer", ["a2c", "ppo"])
def test_plain_and_fast_paths_give_the_same_update(test_dataset, trainer):
    plain, fast = _trained(test_dataset, trainer, "plain"), _trained(test_dataset, trainer, "fast")
    assert torch.equal(plain.storage.actions, fast.storage.actions)  # the same trajectory was sampled
    moved = 0.0
    for (name, p), q in zip(plain.policy.named_parameters(), fast.policy.parameters()):
        torch.testing.assert_close(q, p, rtol=1e-4, atol=1e-5, msg=name)
    first = BatchedTrainer(train_config("quick", [f"data={test_dataset}", *_options(trainer), "speed=plain"]))
    for p, q in zip(first.policy.parameters(), plain.policy.parameters()):
        moved = max(moved, float((p - q).abs().max()))
    assert moved > 1e-4  # the updates changed the weights well beyond the tolerance: the comparison means something


def test_the_plain_path_refuses_a_speed_option():
    for option in ("compile=on", "precision=bf16", "image_cells=on"):
        with pytest.raises(TrainConfigError, match=f"'speed=plain' trains eager.*drop {option}"):
            train_config("quick", ["speed=plain", option])
    with pytest.raises(TrainConfigError, match="'speed' is 'quick'"):
        train_config("quick", ["speed=quick"])
