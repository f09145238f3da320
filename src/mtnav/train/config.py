"""The training config: one typed, frozen dataclass, the ``paper`` and ``quick`` presets, and ``key=value``.

A run is described by a :class:`TrainConfig` (the trainer and its hyper-parameters) plus the model preset and its
overrides, which build a :class:`~mtnav.config.model.ModelConfig`. Both are written to the run's ``config.yaml``
so that a run folder alone says how it was trained, and ``--resume`` rebuilds exactly that run.

``key=value`` items are routed by name: a training key sets the :class:`TrainConfig`, any other key must be a
model option and goes into ``model_overrides``. Values are converted to the field's type; an unknown key or a
value of the wrong type is a :class:`TrainConfigError` naming it.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mtnav.errors import MissingFileError
from mtnav.config.model import ConfigError, ModelConfig, is_model_option, parse_value
from mtnav.contracts import OBSTACLE_CAPACITY, TOMG_THRESHOLD
from mtnav.options import typed_value
from mtnav.train.stopping import PlateauRule
from mtnav.models.presets import preset_config

if TYPE_CHECKING:  # imported where a task is built: the CLI reads this module without loading the env
    from mtnav.env.config import TaskConfig
    from mtnav.env.rewards import RewardConfig

TRAINERS: tuple[str, ...] = ("a2c", "ppo", "a3c")
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
PRECISIONS: tuple[str, ...] = ("fp32", "bf16", "auto")
COMPILE_MODES: tuple[str, ...] = ("off", "on", "auto")  # mtnav.train.compiled (kept torch-free here)
IMAGE_CELLS_MODES: tuple[str, ...] = ("off", "on", "auto")  # mtnav.thinking.cells
DEFAULT_DATA = "data/ithor"


class TrainConfigError(ConfigError):
    """A bad training option; the message names it."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs besides the model. Defaults are the family's A3C settings (peers.md §3)."""

    name: str = ""  # run name: runs/<name>/<time>; default: the training preset's name
    model: str = "small"  # model preset (mtnav.models.presets)
    model_overrides: dict[str, Any] = field(default_factory=dict)
    trainer: str = "a2c"  # a2c | ppo (batched, synchronous) | a3c (Hogwild worker processes)
    # data and the run's length
    data: str = DEFAULT_DATA
    total_steps: int = 0  # environment steps; 0 = no cap (then total_episodes must cap)
    total_episodes: int = 0  # training episodes; 0 = no cap
    # the plateau rule (mtnav.train.stopping): stop once best val SR rose < plateau_delta over plateau_window steps
    plateau_window: int = 0  # environment steps; 0 = off (the run trains to its cap, total_steps)
    plateau_delta: float = 2.0  # SR points
    min_steps: int = 0  # never stop by the rule before this
    # the task (the paper's rules by default; each alternative is this project's earlier behaviour)
    collisions: str = "move_ahead"  # what CP and R_o count: failed MoveAheads | any failed action
    move_ahead_on_collision: bool = True  # the MoveAhead bonus also for a MoveAhead that bumps (paper: "outputs")
    search_reward: str = "correct"  # R_s for a detection of a visible target | for any detection
    history_capacity: int = 0  # exploration memory rows; 0 = every step of the longest episode
    obstacle_capacity: int = OBSTACLE_CAPACITY  # obstacle memory rows (the most recent distinct cells)
    tomg_threshold: float = TOMG_THRESHOLD  # a sighting enters the TOMG above this confidence (the release's 0.4)
    seen_threshold: float = 0.4  # the "navigate to" phase (SSR, NSNPL, R_n) begins at a detection above this
    goals: str = "instance"  # training goals drawn per visible instance (the peers') | uniformly per class
    # rollouts
    num_envs: int = 32  # batched: environments stepped together (per rank)
    rollout: int = 20  # batched: steps per environment per update
    workers: int = 2  # a3c: worker processes
    a3c_rollout: int = 50  # a3c: steps per update, fewer when the episode ends (the family's "up to 50")
    # losses and optimiser
    lr: float = 1e-4
    adam_eps: float = 1e-3  # the family's Adam: eps 1e-3, amsgrad
    amsgrad: bool = True
    gamma: float = 0.99
    gae_lambda: float = 1.0  # the family's "tau"
    entropy_coef: float = 0.01
    value_coef: float = 0.5  # times the 0.5 (R - V)^2 of the value loss, as the family weighs it
    max_grad_norm: float = 100.0
    # ppo
    ppo_epochs: int = 4
    ppo_minibatches: int = 2  # split along environments, so each minibatch keeps whole sequences
    ppo_clip: float = 0.2
    # validation, checkpoints, logging
    val_interval: int = 0  # environment steps between validations; 0 = only at the end
    val_episodes: int = 25  # per room type, the first N of the val lists
    val_envs: int = 32
    ckpt_interval: int = 0  # environment steps between checkpoints; 0 = only at the end
    keep_last: int = 3
    log_interval: int = 1  # updates between TensorBoard / metrics lines
    progress: bool = True
    # reproducibility and hardware
    seed: int = 0
    device: str = "auto"  # auto: cuda when there is one, else cpu
    threads: int = 0  # torch threads a process; 0 = the free cores, re-decided (batched) / 1 (A3C); N reruns exactly
    precision: str = "fp32"  # batched: fp32 | bf16 autocast (bf16 matmuls, fp32 weights) | auto (bf16 where fast)
    compile: str = "auto"  # batched: torch.compile the policy step: off | on | auto (runs >= 200k steps)
    env_workers: int = 0  # batched: step the training envs in K worker processes (0: in this process)
    image_cells: str = "auto"  # batched: the rollout's maps as cells of a table (compact data): off | on | auto

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Refuse inconsistent values with a message naming the option."""
        if self.trainer not in TRAINERS:
            raise TrainConfigError(f"training option 'trainer' is {self.trainer!r}; choose one of {', '.join(TRAINERS)}")
        if self.precision not in PRECISIONS:
            raise TrainConfigError(f"training option 'precision' is {self.precision!r}; choose one of "
                                   f"{', '.join(PRECISIONS)}")
        if self.precision == "bf16" and self.trainer == "a3c":  # auto means fp32 there
            raise TrainConfigError("training option 'precision=bf16' is for the batched trainers (a2c, ppo); the "
                                   "A3C trainer runs in float32, as the paper's")
        if self.compile not in COMPILE_MODES:
            raise TrainConfigError(f"training option 'compile' is {self.compile!r}; choose one of "
                                   f"{', '.join(COMPILE_MODES)}")
        if self.image_cells not in IMAGE_CELLS_MODES:
            raise TrainConfigError(f"training option 'image_cells' is {self.image_cells!r}; choose one of "
                                   f"{', '.join(IMAGE_CELLS_MODES)}")
        if self.device not in DEVICES:
            raise TrainConfigError(f"training option 'device' is {self.device!r}; choose one of {', '.join(DEVICES)}")
        if self.trainer == "a3c" and self.env_workers:
            raise TrainConfigError("training option 'env_workers' is for the batched trainers (a2c, ppo); A3C's "
                                   "workers each step their own env")
        if self.trainer == "a3c" and self.device == "cuda":
            raise TrainConfigError("trainer=a3c runs on the CPU (its workers share memory); set device=cpu")
        if not 0 <= self.seed < 2**31:  # numpy's global seed is 0 .. 2**32 - 1, and each rank adds its rank
            raise TrainConfigError(f"training option 'seed' must be in 0 .. 2**31 - 1, got {self.seed}")
        for name in ("num_envs", "rollout", "workers", "a3c_rollout", "ppo_epochs", "ppo_minibatches", "val_episodes", "val_envs",
                     "keep_last", "log_interval"):
            if getattr(self, name) < 1:
                raise TrainConfigError(f"training option {name!r} must be >= 1, got {getattr(self, name)}")
        for name in ("total_steps", "total_episodes", "val_interval", "ckpt_interval", "threads", "env_workers",
                     "plateau_window", "min_steps"):
            if getattr(self, name) < 0:
                raise TrainConfigError(f"training option {name!r} must be >= 0, got {getattr(self, name)}")
        if self.total_steps == 0 and self.total_episodes == 0:
            raise TrainConfigError("training options 'total_steps' and 'total_episodes' are both 0: set one to cap "
                                   "the run")
        if self.plateau_window:
            if not self.val_interval or self.plateau_window < self.val_interval:
                raise TrainConfigError(f"training option 'plateau_window' ({self.plateau_window}) needs validations "
                                       f"within it: set 'val_interval' to at most {self.plateau_window}")
            if not self.total_steps:
                raise TrainConfigError("training option 'plateau_window' needs 'total_steps' as the run's maximum")
        if self.total_steps and self.min_steps > self.total_steps:
            raise TrainConfigError(f"training option 'min_steps' ({self.min_steps}) is above 'total_steps' "
                                   f"({self.total_steps})")
        for name in ("lr", "adam_eps", "max_grad_norm", "ppo_clip", "plateau_delta"):
            if not getattr(self, name) > 0:
                raise TrainConfigError(f"training option {name!r} must be > 0, got {getattr(self, name)}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise TrainConfigError(f"training option {name!r} must be in [0, 1], got {getattr(self, name)}")
        for name in ("entropy_coef", "value_coef"):
            if getattr(self, name) < 0:
                raise TrainConfigError(f"training option {name!r} must be >= 0, got {getattr(self, name)}")
        try:
            self.task_config()
        except ValueError as e:
            raise TrainConfigError(f"training task option: {e}") from None
        if self.trainer == "ppo" and self.num_envs % self.ppo_minibatches:
            raise TrainConfigError(f"training option 'ppo_minibatches' ({self.ppo_minibatches}) must divide "
                                   f"'num_envs' ({self.num_envs}): minibatches hold whole environments")
        self.model_config()  # the model preset and its overrides must make a valid model

    def plateau_rule(self) -> PlateauRule:
        """The run's early-stopping rule (inactive when ``plateau_window`` is 0)."""
        return PlateauRule(self.plateau_window, self.plateau_delta, self.min_steps)

    def task_config(self, mode: str = "train", rewards: RewardConfig | None = None) -> TaskConfig:
        """The task this run trains (``mode="train"``) or validates on, with the run's task options."""
        from mtnav.env.config import TaskConfig
        from mtnav.env.memory import MemoryConfig
        from mtnav.env.rewards import RewardConfig

        base = rewards or RewardConfig()
        rewards = dataclasses.replace(base, move_ahead_on_collision=self.move_ahead_on_collision,
                                      search_reward=self.search_reward)
        memory = MemoryConfig(history_capacity=self.history_capacity, obstacle_capacity=self.obstacle_capacity,
                              tomg_threshold=self.tomg_threshold)
        return TaskConfig(mode=mode, collisions=self.collisions, goals=self.goals, rewards=rewards, memory=memory,
                          seen_threshold=self.seen_threshold)

    def model_config(self) -> ModelConfig:
        """The model this run trains: the preset with its overrides."""
        cfg = preset_config(self.model, self.model_overrides)
        if cfg.agent != "thinking":
            raise TrainConfigError(f"model preset {self.model!r} has nothing to train (agent={cfg.agent!r})")
        return cfg

    @property
    def run_name(self) -> str:
        return self.name or self.model

    # ---------------------------------------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["model_overrides"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.model_overrides.items()}
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        unknown = sorted(set(data) - set(_types()))
        if unknown:
            raise TrainConfigError(f"unknown training option(s) {', '.join(map(repr, unknown))}")
        data = dict(data)
        if "model_overrides" in data:
            data["model_overrides"] = _typed_model_overrides(data["model_overrides"] or {})
        for key, value in data.items():
            _check_type(key, value)
        return cls(**data)

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def _types() -> dict[str, Any]:
    return typing.get_type_hints(TrainConfig)


def _check_type(key: str, value: Any) -> None:
    kind = _types()[key]
    ok = {int: lambda v: isinstance(v, int) and not isinstance(v, bool),
          float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          bool: lambda v: isinstance(v, bool), str: lambda v: isinstance(v, str)}.get(kind)
    if ok is not None and not ok(value):
        raise TrainConfigError(f"training option {key!r} expects {kind.__name__}, got {value!r}")


def _typed_model_overrides(items: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in items.items():
        typed = parse_value(key, value) if isinstance(value, str) else value
        out[key] = tuple(typed) if isinstance(typed, list) else typed
    return out


def parse_train_value(key: str, text: str) -> Any:
    """The text of a training ``key=text`` as the option's type; a wrong type is an error naming the key."""
    return typed_value(_types()[key], text, f"training option {key!r}", TrainConfigError)


def split_overrides(items: Iterable[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``["lr=3e-4", "lstm_hidden=64"]`` -> (typed training changes, typed model overrides)."""
    train_keys = set(_types()) - {"model_overrides"}
    train: dict[str, Any] = {}
    model: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise TrainConfigError(f"options are key=value, got {item!r}")
        if key in train_keys:
            train[key] = parse_train_value(key, value)
        else:
            try:
                model[key] = parse_value(key, value)
            except ConfigError as e:
                if not is_model_option(key):
                    raise TrainConfigError(
                        f"unknown option {key!r}: not a training option ({', '.join(sorted(train_keys))}) nor a "
                        "model option (see `mtnav model summary`)") from None
                raise TrainConfigError(str(e)) from None
    return train, model


# ------------------------------------------------------------------------------------------------------ presets
# The update schedule both presets share (docs/results/protocol/, 2 seeds): the batched trainer learns with it about
# as much per env step as the paper's A3C (val SR 25.0 vs 23.8 % at 50k); with the field's settings (lr 1e-4, Adam
# eps 1e-3, amsgrad, GAE 1, clip 100, 128 envs) it collapsed to an immediate Done (val SR 7.5 %) from 25k steps on.
LEARNING_SCHEDULE: dict[str, Any] = dict(trainer="a2c", num_envs=32, rollout=20, lr=7e-4, adam_eps=1e-5, amsgrad=False,
                                         gae_lambda=0.95, max_grad_norm=10.0)

# `quick` steps the same 640 samples an update as 128 environments x 5 steps: each kernel of the small model's
# step then runs on 4x the batch, 1.35-1.53x faster on 2 CPU cores (`mtnav bench train --preset quick`), and the
# updates per env step stay the same. Checked against 32 x 20 at equal steps, 2 seeds, best-on-val on 1,000 val
# episodes (docs/results/speed/): MT at 2M SR 82.0 +- 0.2 against 82.4 +- 0.5, DOA at 1.5M 33.7 +- 1.3 against
# 33.1 +- 7.8. At the paper's size it learned less by 400k steps (SR 34.9 +- 4.8 against 56.2 +- 0.0), so
# `paper` keeps 32 x 20, and `quick size=paper` wants `num_envs=32 rollout=20` too.
QUICK_BATCH: dict[str, Any] = dict(num_envs=128, rollout=5)

# `paper`: the seed's settings (3M episodes, R_MA in the first 1/15, the paper-size model) on the batched trainer,
# bf16 matmuls where fast; `trainer=a3c workers=18 lr=1e-4 adam_eps=1e-3 amsgrad=true gae_lambda=1
# max_grad_norm=100` is the paper's own trainer. `quick`: the `small` model, the wider batch, 2M steps (the length
# the learning-curve study, docs/results/curves/, shows still paying within 15 minutes on 2 cores), R_MA in its
# first 1/15, dropout 0.3, validated on 200 val episodes every 250k.
TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    "paper": dict(model="paper", **LEARNING_SCHEDULE, precision="auto", total_episodes=3_000_000,
                  val_interval=2_000_000, val_episodes=250, ckpt_interval=1_000_000),
    "quick": dict(model="small", **{**LEARNING_SCHEDULE, **QUICK_BATCH}, total_steps=2_000_000, val_interval=250_000,
                  val_episodes=50, ckpt_interval=250_000),
}


def train_preset_names() -> tuple[str, ...]:
    return tuple(TRAIN_PRESETS)


def train_config(preset: str, overrides: Iterable[str] = ()) -> TrainConfig:
    """The config of training preset ``preset`` (or of a model preset, trained with the defaults), plus overrides.

    ``model=`` switches the model preset; the preset's own model overrides stay unless overridden again.
    """
    if preset in TRAIN_PRESETS:
        base = dict(TRAIN_PRESETS[preset])
        base.setdefault("name", preset)
    else:
        try:
            preset_config(preset)
        except ConfigError:
            raise TrainConfigError(f"unknown preset {preset!r}: training presets {', '.join(TRAIN_PRESETS)}; or a "
                                   "model preset (mtnav model summary)") from None
        base = dict(model=preset, name=preset, total_steps=1_000_000)
    train, model = split_overrides(overrides)
    base.update(train)
    base["model_overrides"] = {**base.get("model_overrides", {}), **model}
    return TrainConfig.from_dict(base)


def read_config(path: str | Path) -> TrainConfig:
    """A run's ``config.yaml`` back as a :class:`TrainConfig`; errors name the file."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise MissingFileError(f"{path}: no run config (is this a run folder?)") from None
    except yaml.YAMLError as e:
        raise TrainConfigError(f"{path}: not readable YAML ({e})") from None
    if not isinstance(data, dict) or not isinstance(data.get("train"), dict):
        raise TrainConfigError(f"{path}: no 'train' mapping")
    try:
        return TrainConfig.from_dict(data["train"])
    except ConfigError as e:
        raise TrainConfigError(f"{path}: {e}") from None


def write_config(path: str | Path, cfg: TrainConfig) -> None:
    """``config.yaml``: the training config and, for reading, the model config it builds."""
    import yaml

    from mtnav.fileio import atomic_write_text

    doc = {"train": cfg.to_dict(), "model": cfg.model_config().to_dict()}
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False))
