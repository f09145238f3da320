"""The trainers' named hooks: when validation and checkpoints happen, and a researcher's own hook in the loop."""

from __future__ import annotations

from mtnav.config.train_presets import train_config
from mtnav.train.batched import BatchedTrainer
from mtnav.train.hooks import CheckpointHook, Hook, LogHook, RmaWindowHook, Tick, ValidationHook, standard_hooks

TINY = ["num_envs=8", "rollout=10", "val_episodes=1", "val_envs=2", "progress=false", "threads=1",
        "lstm_hidden=32", "fusion_channels=4", "compile=off"]


def test_a_tick_crosses_an_interval_once_per_multiple_passed():
    assert Tick(70, 80).crossed(80) and not Tick(80, 150).crossed(80) and Tick(150, 170).crossed(80)
    assert Tick(0, 500).crossed(80)  # several multiples in one update (A3C's polls): one crossing
    assert not Tick(0, 10**9).crossed(0)  # 0: never (only at the end)


def test_the_standard_hooks_run_in_order_with_the_run_s_intervals():
    cfg = train_config("quick", ["val_interval=160", "ckpt_interval=240", "log_interval=3"])
    hooks = standard_hooks(cfg)
    assert [h.name for h in hooks] == ["rma_window", "log", "validation", "checkpoint"]
    assert isinstance(hooks[0], RmaWindowHook) and hooks[1].every_updates == 3
    assert hooks[2].interval == 160 and hooks[3].interval == 240
    a3c = standard_hooks(cfg, rma=False, log_seconds=1.0)
    assert [h.name for h in a3c] == ["log", "validation", "checkpoint"] and isinstance(a3c[0], LogHook)


class Spy(Hook):
    name = "spy"

    def __init__(self) -> None:
        self.ticks: list[Tick] = []

    def after_update(self, trainer, tick: Tick) -> None:
        self.ticks.append(tick)


def test_the_loop_validates_and_checkpoints_where_the_intervals_fall_and_runs_an_added_hook(test_dataset):
    cfg = train_config("quick", [f"data={test_dataset}", *TINY, "total_steps=480", "val_interval=160",
                                 "ckpt_interval=240"])
    trainer = BatchedTrainer(cfg)  # 8 envs x 10 steps: 80 steps an update
    done: list[tuple[str, int]] = []
    validate, checkpoint = trainer.validate, trainer.checkpoint
    trainer.validate = lambda: (done.append(("val", trainer.steps)), validate())[1]
    trainer.checkpoint = lambda: (done.append(("ckpt", trainer.steps)), checkpoint())[1]
    spy = Spy()
    trainer.hooks.append(spy)
    assert [type(h) for h in trainer.hooks[-3:-1]] == [ValidationHook, CheckpointHook]
    result = trainer.train()
    assert [t.steps for t in spy.ticks] == [80, 160, 240, 320, 400, 480]
    assert [t.before for t in spy.ticks] == [0, 80, 160, 240, 320, 400]
    assert all("loss" in t.losses or t.losses for t in spy.ticks) and spy.ticks[-1].fps > 0
    # during the run at 160 and 320 (and 240 for the checkpoint); at 480 the run is over, so only the final pair
    assert done == [("val", 160), ("ckpt", 240), ("val", 320), ("val", 480), ("ckpt", 480)]
    assert result["steps"] == 480


def test_the_hooks_leave_the_update_alone_validating_mid_run_gives_the_weights_of_a_bare_loop(test_dataset):
    # a fixed R_MA window (the env counts it), so the one hook that changes training, rma_window, has nothing to do
    items = [f"data={test_dataset}", *TINY, "total_steps=240", "rma_episodes=20"]
    hooked = BatchedTrainer(train_config("quick", [*items, "val_interval=80", "ckpt_interval=80"]))
    hooked.train()  # validates (and would checkpoint) after every update
    bare = BatchedTrainer(train_config("quick", items))
    for _ in range(3):  # the same three updates and counters, no hook between them
        ended, started = bare.collect()
        bare.started += started
        bare.update()
    assert hooked.param_digest() == bare.param_digest()
