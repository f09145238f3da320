"""The training config: one typed, frozen dataclass, the ``paper`` and ``quick`` presets, and ``key=value``.

A run is described by a :class:`TrainConfig`: the trainer and its hyper-parameters, the task it trains
(:class:`~mtnav.config.task.TaskConfig`) and the model preset with its overrides, which build a
:class:`~mtnav.config.model.ModelConfig`. Shown whole (:func:`run_tree`, ``mtnav config show``) it is one nested
configuration of three sections, ``train``, ``task`` (``rewards``, ``memory``) and ``model`` (``options.<thinking>``);
that is what the run's ``config.yaml`` holds, so a run folder alone says how it was trained and ``--resume``
rebuilds exactly that run.

``key=value`` items (:func:`with_items`) name a leaf by its path (``task.rewards.success=10``) or by its name alone
where that is unique (``lr=3e-4``, ``collisions=any``, ``lstm_hidden=64``); OmegaConf types them
(:mod:`mtnav.config.options`) and the dataclasses check their rules, so an unknown key or a bad value is a
:class:`TrainConfigError` naming it.
"""

from __future__ import annotations

import dataclasses
import os
import typing
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mtnav.config.model import ConfigError, ModelConfig, flat_options, model_tree, parse_overrides
from mtnav.config.task import LEGACY_OBSTACLE_REPEATS, PROGRAM_SET, RewardConfig, TaskConfig, task_tree
from mtnav.config.task import with_items as task_with_items
from mtnav.errors import MissingFileError, OptionError
from mtnav.config.model_presets import preset_config
from mtnav.config.options import Tree, flat, parse_items
from mtnav.config.sections import (COMPILE_MODES, DEVICES, IMAGE_CELLS_MODES, PRECISIONS, SPEEDS,  # noqa: F401
                                   TRAINERS, UPPER_BOUNDS, Sections, TrainConfigError, check_across, sections_of)
from mtnav.config.stopping import PlateauRule

DEFAULT_DATA = "data/ithor"
_DEFERRED: ContextVar[bool] = ContextVar("mtnav_deferred_validation", default=False)


@contextmanager
def deferred_validation() -> Iterator[None]:
    """Configs made inside are not validated: a preset and its overrides are merged first and the result
    validated once (:func:`mtnav.config.run.run_config`)."""
    token = _DEFERRED.set(True)
    try:
        yield
    finally:
        _DEFERRED.reset(token)


# What one rollout sample of the batched trainer holds at most: the 512 x 7 x 7 float32 image dominates.
SAMPLE_BYTES = 512 * 7 * 7 * 4


def check_rollout_memory(num_envs: int, rollout: int, trainer: str, memory: int | None = None) -> None:
    """Refuse a batched rollout (``num_envs`` x ``rollout`` samples) that the machine's memory cannot hold: a fact of
    the machine that trains, checked before a training writes anything (a config read elsewhere is not refused)."""
    if trainer == "a3c":
        return
    memory = physical_memory() if memory is None else memory
    need = num_envs * (rollout + 1) * SAMPLE_BYTES
    if memory and need > memory:
        raise TrainConfigError(f"training options 'num_envs' x 'rollout' ({num_envs:,} x {rollout:,}) need about "
                               f"{need / 2**30:,.1f} GiB for one rollout, more than this machine's "
                               f"{memory / 2**30:,.1f} GiB of memory")


def physical_memory() -> int:
    """This machine's memory in bytes (0 where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 0


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs besides the model. Defaults are the family's A3C settings (peers.md §3)."""

    name: str = ""  # run name: runs/<name>/<time>; default: the training preset's name
    model: str = "small"  # model preset (mtnav.config.model_presets)
    model_overrides: dict[str, Any] = field(default_factory=dict)
    trainer: str = "a2c"  # a2c | ppo (batched, synchronous) | a3c (Hogwild worker processes)
    # data and the run's length
    data: str = DEFAULT_DATA
    total_steps: int = 0  # environment steps; 0 = no cap (then total_episodes must cap)
    total_episodes: int = 0  # training episodes; 0 = no cap
    # the plateau rule (mtnav.config.stopping): stop once best val SR rose < plateau_delta over plateau_window steps
    plateau_window: int = 0  # environment steps; 0 = off (the run trains to its cap, total_steps)
    plateau_delta: float = 2.0  # SR points
    min_steps: int = 0  # never stop by the rule before this
    # the task: the paper's rules by default (mtnav.config.task); its mode and R_MA window are the trainer's
    task: TaskConfig = field(default_factory=TaskConfig)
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
    speed: str = "fast"  # batched: fast (the above, mtnav.speed) | plain (eager, fp32, dense maps: the same update)

    def __post_init__(self) -> None:
        if not _DEFERRED.get():  # inside deferred_validation() the caller validates the finished config once
            self.validate()

    def validate(self) -> None:
        """Refuse inconsistent values with a message naming the option: each section checks its own options as it
        is made (:mod:`mtnav.config.sections`), then the rules across them, then the model (built once, kept)."""
        check_across(self, self.sections)
        self.model_config()  # the model preset and its overrides must make a valid model

    @property
    def sections(self) -> Sections:
        """The typed sections of this config: ``algorithm``, ``speed``, ``validation``, ``checkpoints``."""
        return sections_of(self)

    def plateau_rule(self) -> PlateauRule:
        """The run's early-stopping rule (inactive when ``plateau_window`` is 0)."""
        return PlateauRule(self.plateau_window, self.plateau_delta, self.min_steps)

    def task_config(self, mode: str = "train", rewards: RewardConfig | None = None) -> TaskConfig:
        """The task this run trains (``mode="train"``) or validates on; ``rewards``: what the trainer pays
        (:func:`mtnav.train.envs.reward_config`, built over ``task.rewards``), default the run's own."""
        return dataclasses.replace(self.task, mode=mode, rewards=rewards or self.task.rewards)

    def model_config(self) -> ModelConfig:
        """The model this run trains: the preset with its overrides, built on the first call and kept (both
        configs are frozen; a ``replace()`` makes a new config, which builds its own)."""
        cfg = self.__dict__.get("_model")
        if cfg is None:
            cfg = preset_config(self.model, self.model_overrides)
            if cfg.agent != "thinking":
                raise TrainConfigError(f"model preset {self.model!r} has nothing to train (agent={cfg.agent!r})")
            object.__setattr__(self, "_model", cfg)
        return cfg

    @property
    def run_name(self) -> str:
        return self.name or self.model

    # ---------------------------------------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict[str, Any]:
        """The config's own shape (what checkpoints store): the training fields, ``model`` and ``model_overrides``
        (the preset and what differs from it) and ``task`` (the options a user sets, nested)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["model_overrides"] = _lists(self.model_overrides)
        d["task"] = task_tree(self.task)[0]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """The config of :meth:`to_dict`'s mapping, every value checked against its type; a mapping stored before
        the task was nested (its options flat, ``collisions``, ``tomg_threshold``, ...) is read too."""
        data = dict(data)
        task = data.pop("task", None) or {}
        overrides = data.pop("model_overrides", None) or {}
        flat_task = {k: data.pop(k) for k in LEGACY_TASK_OPTIONS if k in data}
        if legacy_memory(task, flat_task):  # a run or checkpoint from before the option: it kept each obstacle once
            flat_task["memory.obstacle_repeats"] = LEGACY_OBSTACLE_REPEATS
        if not isinstance(task, Mapping) or not isinstance(overrides, Mapping):
            raise TrainConfigError("training options 'task' and 'model_overrides' must be mappings")
        try:
            train = parse_items(*_train_section(), data, "training option")
            task_cfg = task_with_items(TaskConfig(), {**flat(task, skip=PROGRAM_SET), **flat_task})
            model = parse_overrides(overrides)
        except OptionError as e:
            raise TrainConfigError(str(e)) from None
        return cls(**train, task=task_cfg, model_overrides=model)

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


# Task options that sat flat in a TrainConfig before the task was nested (read from older runs and checkpoints).
LEGACY_TASK_OPTIONS = ("collisions", "move_ahead_on_collision", "search_reward", "history_capacity",
                       "obstacle_capacity", "tomg_threshold", "seen_threshold", "goals")
SHORT_NAMES = {"model": "model.preset"}  # `model=paper` switches the model preset, as it always has


def legacy_memory(task: Any, flat_task: Mapping[str, Any]) -> bool:
    """Whether a stored task (a run's config.yaml, a checkpoint's) predates ``memory.obstacle_repeats``: it has a
    memory section without the key, or the flat options of the oldest format."""
    memory = task.get("memory") if isinstance(task, Mapping) else None
    return bool(flat_task) or (isinstance(memory, Mapping) and "obstacle_repeats" not in memory)


def _train_section() -> tuple[Tree, Tree]:
    """(defaults, types) of the training fields proper (the task and the model overrides are sections of their
    own)."""
    hints = typing.get_type_hints(TrainConfig)
    own = [f for f in dataclasses.fields(TrainConfig) if f.name not in ("task", "model_overrides")]
    return {f.name: f.default for f in own}, {f.name: hints[f.name] for f in own}


def run_tree(cfg: TrainConfig) -> tuple[Tree, Tree]:
    """(values, types) of the whole run as one nested configuration: ``train``, ``task``, ``model`` (the preset
    resolved: every model option, ``preset`` naming where it came from)."""
    train_values, train_kinds = _train_section()
    train_values = {k: getattr(cfg, k) for k in train_values if k != "model"}
    train_kinds = {k: v for k, v in train_kinds.items() if k != "model"}
    task_values, task_kinds = task_tree(cfg.task)
    model_values, model_kinds = model_tree(cfg.model_config())
    return ({"train": train_values, "task": task_values, "model": {"preset": cfg.model, **model_values}},
            {"train": train_kinds, "task": task_kinds, "model": {"preset": str, **model_kinds}})


def from_run_tree(tree: Mapping[str, Any]) -> TrainConfig:
    """The config of a :func:`run_tree` (a run's ``config.yaml``): the model as its preset plus what differs."""
    model = dict(tree.get("model") or {})
    preset = model.pop("preset", TrainConfig.model)
    given = flat_options(model)
    try:
        default = flat_options(model_tree(preset_config(preset))[0])
    except ConfigError as e:
        raise TrainConfigError(str(e)) from None
    overrides = {k: v for k, v in given.items() if _lists(default.get(k)) != _lists(v)}
    return TrainConfig.from_dict({**(tree.get("train") or {}), "model": preset, "task": tree.get("task") or {},
                                  "model_overrides": overrides})


def with_items(cfg: TrainConfig, items: Iterable[str] | Mapping[str, Any]) -> TrainConfig:
    """``cfg`` with ``key=value`` items applied: any leaf of :func:`run_tree` by path or unique name."""
    return apply_items(cfg, items)[0]


def apply_items(cfg: TrainConfig, items: Iterable[str] | Mapping[str, Any]) -> tuple[TrainConfig, tuple[str, ...]]:
    """:func:`with_items`, and the fields the items set (what a resumed run compares), from one parse."""
    changes = _changes(cfg, items)
    names = tuple(changes)
    task = changes.pop("task", None)
    model = changes.pop("model_overrides", None)
    new = cfg.replace(**changes, task=task_with_items(cfg.task, task) if task else cfg.task,
                      model_overrides={**cfg.model_overrides, **(model or {})})
    return new, names


def item_fields(cfg: TrainConfig, items: Iterable[str]) -> dict[str, Any]:
    """The fields of ``cfg`` that ``items`` set, with their values in ``cfg`` (what a resumed run compares)."""
    return {name: getattr(cfg, name) for name in _changes(cfg, items)}


def _changes(cfg: TrainConfig, items: Iterable[str] | Mapping[str, Any]) -> dict[str, Any]:
    """``items`` by field: training fields by name, ``task`` as ``{path: value}``, ``model_overrides`` flat."""
    try:
        parsed = parse_items(*run_tree(cfg), items, "option", SHORT_NAMES)
    except OptionError as e:
        raise TrainConfigError(str(e)) from None
    out: dict[str, Any] = {}
    for path, value in parsed.items():
        section, _, rest = path.partition(".")
        if section == "train":
            out[rest] = value
        elif section == "task":
            out.setdefault("task", {})[rest] = value
        elif rest == "preset":
            out["model"] = value
        else:
            out.setdefault("model_overrides", {})[rest.rpartition(".")[2]] = value
    return out


def read_config(path: str | Path) -> TrainConfig:
    """A run's ``config.yaml`` back as a :class:`TrainConfig`; errors name the file. One written before the config
    was nested (``train`` flat, ``model`` for reading only) is read too."""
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
        if "task" in data:
            return from_run_tree(data)
        return TrainConfig.from_dict(data["train"])
    except ConfigError as e:
        raise TrainConfigError(f"{path}: {e}") from None


def show_config(cfg: TrainConfig) -> str:
    """The whole run as YAML: what ``mtnav config show`` prints and ``config.yaml`` holds."""
    import yaml

    values = run_tree(cfg)[0]
    return yaml.safe_dump(_lists(values), sort_keys=False)


def _lists(tree: Any) -> Any:
    """Tuples as lists, in a value or a tree of them (what YAML and JSON write)."""
    if isinstance(tree, dict):
        return {k: _lists(v) for k, v in tree.items()}
    return list(tree) if isinstance(tree, tuple) else tree


def write_config(path: str | Path, cfg: TrainConfig) -> None:
    """``config.yaml``: the run's whole nested configuration (:func:`run_tree`)."""
    from mtnav.fileio import atomic_write_text

    atomic_write_text(path, show_config(cfg))
