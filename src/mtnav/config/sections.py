"""The training config's sections, each a frozen dataclass that checks its own options when it is made.

A :class:`~mtnav.config.train.TrainConfig` stores its options flat, by the ``key=value`` names every command,
budget file and ``config.yaml`` uses; its sections (``cfg.sections``) are typed views of them for the code that
reads one concern:

- :class:`Algorithm`: the trainer (a2c, ppo, a3c), its rollouts, losses and optimiser;
- :class:`Speed`: device, threads, precision, compile, env workers, maps as cells (mtnav.speed's options);
- :class:`Validation`: when and on what the run validates, and the plateau rule that may stop it;
- :class:`Checkpoints`: when checkpoints are written and how many are kept.

What ties two sections (A3C runs on the CPU in float32 without env workers; the plateau rule needs the run's cap)
is checked by :func:`check_across`, once the sections are made.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from mtnav.config.model import ConfigError
from mtnav.config.options import check_seed
from mtnav.errors import OptionError

TRAINERS: tuple[str, ...] = ("a2c", "ppo", "a3c")
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
PRECISIONS: tuple[str, ...] = ("fp32", "bf16", "auto")
COMPILE_MODES: tuple[str, ...] = ("off", "on", "auto")  # mtnav.train.compiled (kept torch-free here)
IMAGE_CELLS_MODES: tuple[str, ...] = ("off", "on", "auto")  # mtnav.thinking.cells
SPEEDS: tuple[str, ...] = ("fast", "plain")  # mtnav.speed (kept torch-free here)

# The largest value each size and count may take: far beyond any run (the paper's 3M episodes are about 2e8
# steps), and small enough that a typo such as num_envs=1e20 is refused by name instead of crashing an allocation.
UPPER_BOUNDS: dict[str, int] = {"num_envs": 1 << 16, "val_envs": 1 << 16, "rollout": 100_000, "workers": 4096,
                                "a3c_rollout": 100_000, "ppo_epochs": 10_000, "ppo_minibatches": 1 << 16,
                                "val_episodes": 10_000_000, "keep_last": 1_000_000, "log_interval": 10**9,
                                "threads": 4096, "env_workers": 4096, "total_steps": 10**13,
                                "total_episodes": 10**12, "val_interval": 10**13, "ckpt_interval": 10**13,
                                "plateau_window": 10**13, "min_steps": 10**13}


class TrainConfigError(ConfigError):
    """A bad training option; the message names it."""


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise TrainConfigError(f"training option {name!r} is {value!r}; choose one of {', '.join(allowed)}")


def check_numbers(section: Any, at_least_one: tuple[str, ...] = (), non_negative: tuple[str, ...] = (),
                  positive: tuple[str, ...] = (), unit: tuple[str, ...] = ()) -> None:
    """The rules every number follows, for the fields of ``section`` named: >= 1, >= 0, > 0, in [0, 1]; every
    float finite; every size and count under its :data:`UPPER_BOUNDS`."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise TrainConfigError(f"training option {f.name!r} must be a finite number, got {value}")
    for name in at_least_one:
        if getattr(section, name) < 1:
            raise TrainConfigError(f"training option {name!r} must be >= 1, got {getattr(section, name)}")
    for name in non_negative:
        if getattr(section, name) < 0:
            raise TrainConfigError(f"training option {name!r} must be >= 0, got {getattr(section, name)}")
    for f in dataclasses.fields(section):
        most = UPPER_BOUNDS.get(f.name)
        if most is not None and getattr(section, f.name) > most:
            raise TrainConfigError(f"training option {f.name!r} must be at most {most:,}, got "
                                   f"{getattr(section, f.name):,}")
    for name in positive:
        if not getattr(section, name) > 0:
            raise TrainConfigError(f"training option {name!r} must be > 0, got {getattr(section, name)}")
    for name in unit:
        if not 0.0 <= getattr(section, name) <= 1.0:
            raise TrainConfigError(f"training option {name!r} must be in [0, 1], got {getattr(section, name)}")


@dataclass(frozen=True)
class Algorithm:
    """The trainer and what it optimises: rollouts, returns, losses, Adam, PPO's epochs."""

    trainer: str
    num_envs: int
    rollout: int
    workers: int
    a3c_rollout: int
    lr: float
    adam_eps: float
    amsgrad: bool
    gamma: float
    gae_lambda: float
    entropy_coef: float
    value_coef: float
    max_grad_norm: float
    ppo_epochs: int
    ppo_minibatches: int
    ppo_clip: float

    def __post_init__(self) -> None:
        _choice("trainer", self.trainer, TRAINERS)
        check_numbers(self, at_least_one=("num_envs", "rollout", "workers", "a3c_rollout", "ppo_epochs",
                                          "ppo_minibatches"),
                      non_negative=("entropy_coef", "value_coef"), positive=("lr", "adam_eps", "max_grad_norm",
                                                                             "ppo_clip"),
                      unit=("gamma", "gae_lambda"))
        if self.trainer == "ppo" and self.num_envs % self.ppo_minibatches:
            raise TrainConfigError(f"training option 'ppo_minibatches' ({self.ppo_minibatches}) must divide "
                                   f"'num_envs' ({self.num_envs}): minibatches hold whole environments")


@dataclass(frozen=True)
class Speed:
    """Where and how fast the batched trainer runs (``speed=plain``: eager, float32, dense maps)."""

    device: str
    threads: int
    precision: str
    compile: str
    env_workers: int
    image_cells: str
    speed: str

    def __post_init__(self) -> None:
        _choice("precision", self.precision, PRECISIONS)
        _choice("compile", self.compile, COMPILE_MODES)
        _choice("image_cells", self.image_cells, IMAGE_CELLS_MODES)
        _choice("speed", self.speed, SPEEDS)
        if self.speed == "plain":
            asked = [f"{k}={v}" for k, v in (("precision", self.precision), ("compile", self.compile),
                                              ("image_cells", self.image_cells)) if v in ("bf16", "on")]
            if asked:
                raise TrainConfigError(f"training option 'speed=plain' trains eager, in float32, on dense maps: drop "
                                       f"{', '.join(asked)}")
        _choice("device", self.device, DEVICES)
        check_numbers(self, non_negative=("threads", "env_workers"))


@dataclass(frozen=True)
class Validation:
    """When the run validates, on how many episodes, and the plateau rule (mtnav.config.stopping)."""

    val_interval: int
    val_episodes: int
    val_envs: int
    plateau_window: int
    plateau_delta: float
    min_steps: int

    def __post_init__(self) -> None:
        check_numbers(self, at_least_one=("val_episodes", "val_envs"),
                      non_negative=("val_interval", "plateau_window", "min_steps"), positive=("plateau_delta",))
        if self.plateau_window and (not self.val_interval or self.plateau_window < self.val_interval):
            raise TrainConfigError(f"training option 'plateau_window' ({self.plateau_window}) needs validations "
                                   f"within it: set 'val_interval' to at most {self.plateau_window}")


@dataclass(frozen=True)
class Checkpoints:
    """When checkpoints are written (0: only at the end) and how many periodic ones are kept."""

    ckpt_interval: int
    keep_last: int

    def __post_init__(self) -> None:
        check_numbers(self, at_least_one=("keep_last",), non_negative=("ckpt_interval",))


class Sections(NamedTuple):
    algorithm: Algorithm
    speed: Speed
    validation: Validation
    checkpoints: Checkpoints


def sections_of(cfg: Any) -> Sections:
    """The sections of a flat training config, each checked as it is made."""
    def make(kind: type) -> Any:
        return kind(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(kind)})

    return Sections(make(Algorithm), make(Speed), make(Validation), make(Checkpoints))


def check_across(cfg: Any, sections: Sections) -> None:
    """The rules that tie the sections to each other and to the run's own options (cap, seed, logging)."""
    algo, speed, val = sections.algorithm, sections.speed, sections.validation
    if speed.precision == "bf16" and algo.trainer == "a3c":  # auto means fp32 there
        raise TrainConfigError("training option 'precision=bf16' is for the batched trainers (a2c, ppo); the "
                               "A3C trainer runs in float32, as the paper's")
    if algo.trainer == "a3c" and speed.env_workers:
        raise TrainConfigError("training option 'env_workers' is for the batched trainers (a2c, ppo); A3C's "
                               "workers each step their own env")
    if algo.trainer == "a3c" and speed.device == "cuda":
        raise TrainConfigError("trainer=a3c runs on the CPU (its workers share memory); set device=cpu")
    try:  # numpy's global seed is 0 .. 2**32 - 1, and each rank adds its rank
        check_seed(cfg.seed, "training option 'seed'")
    except OptionError as e:
        raise TrainConfigError(str(e)) from None
    check_numbers(_RunOwn(cfg.total_steps, cfg.total_episodes, cfg.log_interval), at_least_one=("log_interval",),
                  non_negative=("total_steps", "total_episodes"))
    if cfg.total_steps == 0 and cfg.total_episodes == 0:
        raise TrainConfigError("training options 'total_steps' and 'total_episodes' are both 0: set one to cap "
                               "the run")
    if val.plateau_window and not cfg.total_steps:
        raise TrainConfigError("training option 'plateau_window' needs 'total_steps' as the run's maximum")
    if cfg.total_steps and val.min_steps > cfg.total_steps:
        raise TrainConfigError(f"training option 'min_steps' ({val.min_steps}) is above 'total_steps' "
                               f"({cfg.total_steps})")


@dataclass(frozen=True)
class _RunOwn:
    """The run's own numbers (not of a section), checked by the same rules."""

    total_steps: int
    total_episodes: int
    log_interval: int
