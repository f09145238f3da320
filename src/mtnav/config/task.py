"""The task's options: episode lengths, the metric rules, the reward's terms and the agent's memories.

They sit beneath every layer that reads them (the envs, the trainers, the evaluator, the command line), hold no
arrays and import neither numpy nor torch. :func:`task_tree` is their nested view, the ``task`` section of a run's
configuration (``task.rewards.success``, ``task.memory.tomg_capacity``, ...), and :func:`with_items` applies
``key=value`` items to a task, as ``mtnav eval --task`` does.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from mtnav.constants import MOVE_AHEAD
from mtnav.contracts import DEFAULT_HISTORY_CAPACITY, OBSTACLE_CAPACITY, TOMG_CAPACITY, TOMG_THRESHOLD
from mtnav.errors import OptionError
from mtnav.config.options import Tree, apply_items, dataclass_tree

# The most rows a memory may keep and steps an episode may take: an episode of the field runs 200 steps at most, so
# these refuse a typo (1e12) by name rather than in an allocation.
MAX_MEMORY_ROWS = 1_000_000
MAX_EPISODE_STEPS = 1_000_000
LEGACY_OBSTACLE_REPEATS = False  # what a run or checkpoint written before `memory.obstacle_repeats` existed kept
ZS_DETECTORS = ("open", "blind")

PAPER_META_ABILITY_EPISODES = 200_000  # the paper's C
PAPER_TRAINING_EPISODES = 3_000_000
SEARCH_REWARDS: tuple[str, ...] = ("correct", "detected")


@dataclass(frozen=True)
class RewardConfig:
    """The reward's terms and schedule; defaults are the paper's values."""

    step: float = -0.01
    move_ahead: float = 0.01
    move_ahead_on_collision: bool = True
    success: float = 5.0
    search: float = 0.01
    navigation: float = 0.01
    exploration: float = -0.01
    obstacle: float = -0.01
    meta_ability_episodes: int | None = PAPER_META_ABILITY_EPISODES
    search_reward: str = "correct"  # correct: detected and visible | detected: any detection above the threshold
    extra: tuple[tuple[str, float], ...] = ()  # plug-in R_MA terms paid: (registered name, weight)

    def __post_init__(self) -> None:
        if self.search_reward not in SEARCH_REWARDS:
            raise OptionError(f"task option 'rewards.search_reward' must be one of {SEARCH_REWARDS}, got {self.search_reward!r}")
        if self.meta_ability_episodes is not None and self.meta_ability_episodes < 0:
            raise OptionError("task option 'rewards.meta_ability_episodes' must be >= 0 or None, "
                             f"got {self.meta_ability_episodes}")

    def meta_ability_active(self, training_episode: int) -> bool:
        """Whether R_MA is paid in the ``training_episode``-th (0-based) training episode."""
        return self.meta_ability_episodes is None or training_episode < self.meta_ability_episodes

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RewardConfig":
        """Build from a config mapping, naming any key that is not a reward option."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise OptionError(f"unknown reward option(s) {', '.join(unknown)}: choose from {', '.join(sorted(known))}")
        d = dict(d)
        if "extra" in d:  # JSON gives lists
            d["extra"] = tuple((str(n), float(w)) for n, w in d["extra"])
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class MemoryConfig:
    """Capacities and the TOMG threshold; the defaults are the paper's (27 TOMG nodes, confidence > 0.4).

    ``history_capacity`` 0 means "every step of the longest episode": the task config resolves it (201 for the
    field's 200-step living-room episodes), as the paper's exploration memory keeps every visited node; standing
    alone (without a task config) it is :data:`DEFAULT_HISTORY_CAPACITY`. A positive value is a FIFO of that size
    (100 was this project's earlier default).

    ``obstacle_repeats``: every colliding MoveAhead adds its cell to the obstacle memory, a wall hit again included,
    as the release's obstacle graph appends a node at every failed move (and its mean then weighs a wall by how often
    it was hit). ``False`` keeps each cell once (this project's rule before issue #32, :data:`LEGACY_OBSTACLE_REPEATS`
    for runs and checkpoints that predate the option): repeated bumps then leave the obstacle input unchanged, and a
    greedy agent facing a wall sees the same observation at every bump.
    """

    tomg_capacity: int = TOMG_CAPACITY
    tomg_threshold: float = TOMG_THRESHOLD
    history_capacity: int = 0
    obstacle_capacity: int = OBSTACLE_CAPACITY
    obstacle_repeats: bool = True

    def __post_init__(self) -> None:
        for name in ("tomg_capacity", "obstacle_capacity"):
            if int(getattr(self, name)) < 1:
                raise OptionError(f"task option 'memory.{name}' must be >= 1, got {getattr(self, name)}")
        if int(self.history_capacity) < 0:
            raise OptionError(f"task option 'memory.history_capacity' must be >= 1, or 0 for the longest episode, got "
                             f"{self.history_capacity}")
        for name in ("tomg_capacity", "obstacle_capacity", "history_capacity"):
            if int(getattr(self, name)) > MAX_MEMORY_ROWS:
                raise OptionError(f"task option 'memory.{name}' must be at most {MAX_MEMORY_ROWS:,}, got "
                                  f"{getattr(self, name):,}")

    @property
    def history_rows(self) -> int:
        """The exploration memory's rows: ``history_capacity``, or the default when it is left to the task (0)."""
        return self.history_capacity or DEFAULT_HISTORY_CAPACITY


MODES = ("train", "eval")
COLLISIONS = ("move_ahead", "any")
GOAL_DRAWS = ("instance", "class")  # training goals: per visible instance (the peers') | uniform per class


@dataclass(frozen=True)
class TaskConfig:
    """Episode lengths, the "target seen" threshold, rewards and memory capacities.

    ``seen_threshold``: the target counts as *seen* (search reward R_s, start of the "navigate to" phase for R_n
    and NSNPL) at a state where its best detection's confidence exceeds it, as MT's own code starts that phase when
    its TOMG gets a node; a state from which the target is visible within 1.5 m counts as seen too, so every
    successful episode has seen its target.

    ``collisions``: which failed actions are collisions with an obstacle, for CP and R_o. ``move_ahead`` (the
    paper: "collisions with obstacles") counts a MoveAhead that is not an edge of the graph; ``any`` also counts a
    LookUp at the top or a LookDown at the bottom horizon (about a sixth of a random agent's actions). Either way a
    failed action leaves the state unchanged.

    ``zs_detector``: what the detector reports of a zero-shot model's unseen classes when it is *evaluated* (while
    training it never reports them, the paper's appendix C): ``open`` reports every class by name, as an
    open-vocabulary detector would, ``blind`` never reports the unseen ones. Either way the agent is not told
    which row is its target: :mod:`mtnav.env.zeroshot`.

    ``goals``: how a training episode's goal is drawn among the classes reachable from its start: per visible
    instance (``instance``, the peers' episode code picks an object of a target type) or uniformly per class.

    ``memory.history_capacity`` 0 (the default) sizes the exploration memory to the longest episode of the mode
    plus its start (31 rows when training, 201 when evaluating), so every visited state is kept, as the paper's
    exploration thinking does, and training pays for no rows it can never fill; :attr:`resolved_memory` is what
    the envs build.
    """

    mode: str = "train"
    max_steps_train: int = 30
    max_steps_eval: int = 100
    max_steps_eval_living_room: int = 200
    seen_threshold: float = 0.4
    collisions: str = "move_ahead"
    goals: str = "instance"
    zs_detector: str = "open"
    rewards: RewardConfig = field(default_factory=RewardConfig)
    memory: MemoryConfig = field(default_factory=MemoryConfig)

    def __post_init__(self) -> None:
        if self.zs_detector not in ZS_DETECTORS:
            raise OptionError(f"task option 'zs_detector' must be one of {ZS_DETECTORS}, got {self.zs_detector!r}")
        if self.mode not in MODES:
            raise OptionError(f"task option 'mode' must be one of {MODES}, got {self.mode!r}")
        if self.collisions not in COLLISIONS:
            raise OptionError(f"task option 'collisions' must be one of {COLLISIONS}, got {self.collisions!r}")
        if self.goals not in GOAL_DRAWS:
            raise OptionError(f"task option 'goals' must be one of {GOAL_DRAWS}, got {self.goals!r}")
        for name in ("max_steps_train", "max_steps_eval", "max_steps_eval_living_room"):
            if int(getattr(self, name)) < 1:
                raise OptionError(f"task option '{name}' must be >= 1, got {getattr(self, name)}")
            if int(getattr(self, name)) > MAX_EPISODE_STEPS:
                raise OptionError(f"task option '{name}' must be at most {MAX_EPISODE_STEPS:,}, got "
                                  f"{getattr(self, name):,}")

    def max_steps(self, room_type: str) -> int:
        """The step limit of an episode in a room of this type, in the current mode."""
        if self.mode == "train":
            return self.max_steps_train
        return self.max_steps_eval_living_room if room_type == "living_room" else self.max_steps_eval

    @property
    def longest_episode(self) -> int:
        """The most steps an episode of the current mode can take."""
        if self.mode == "train":
            return self.max_steps_train
        return max(self.max_steps_eval, self.max_steps_eval_living_room)

    @property
    def resolved_memory(self) -> MemoryConfig:
        """The memory config with ``history_capacity`` 0 replaced by the longest episode's steps plus the start."""
        if self.memory.history_capacity:
            return self.memory
        return replace(self.memory, history_capacity=self.longest_episode + 1)

    def obstacle_hits(self, action, failed):
        """Which failed actions are collisions with an obstacle (scalars or arrays), per ``collisions``."""
        return failed if self.collisions == "any" else failed & (action == MOVE_AHEAD)

    def with_mode(self, mode: str) -> "TaskConfig":
        return replace(self, mode=mode)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TaskConfig":
        """From a config mapping (``rewards`` and ``memory`` as nested mappings), naming any unknown key."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise OptionError(f"unknown task option(s) {', '.join(unknown)}: choose from {', '.join(sorted(known))}")
        d = dict(d)
        if isinstance(d.get("rewards"), dict):
            d["rewards"] = RewardConfig.from_dict(d["rewards"])
        if isinstance(d.get("memory"), dict):
            mem_known = {f.name for f in fields(MemoryConfig)}
            bad = sorted(set(d["memory"]) - mem_known)
            if bad:
                raise OptionError(f"unknown memory option(s) {', '.join(bad)}: "
                                 f"choose from {', '.join(sorted(mem_known))}")
            d["memory"] = MemoryConfig(**d["memory"])
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# What the program sets, not the user: the mode (the trainer trains, the evaluator evaluates), the R_MA window (the
# model's ``rma``) and the plug-in terms paid (the model's thinkings).
PROGRAM_SET = ("mode", "rewards.meta_ability_episodes", "rewards.extra")


def task_tree(cfg: TaskConfig) -> tuple[Tree, Tree]:
    """(values, types) of the options a user sets, as the ``task`` section of a run's configuration."""
    return dataclass_tree(cfg, PROGRAM_SET)


def with_items(cfg: TaskConfig, items: Iterable[str] | Mapping[str, Any], what: str = "task option") -> TaskConfig:
    """``cfg`` with ``key=value`` items (full paths such as ``rewards.success`` or unique leaf names such as
    ``collisions``) applied; the options the program sets are kept."""
    values, kinds = task_tree(cfg)
    tree = apply_items(values, kinds, items, what)
    rewards = {**tree["rewards"], "meta_ability_episodes": cfg.rewards.meta_ability_episodes,
               "extra": cfg.rewards.extra}
    return TaskConfig.from_dict({**tree, "mode": cfg.mode, "rewards": rewards})
