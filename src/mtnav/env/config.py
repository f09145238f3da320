"""Options of the navigation task, shared by the single and the vector environment."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from mtnav.constants import MOVE_AHEAD
from mtnav.env.memory import MemoryConfig
from mtnav.env.rewards import RewardConfig
from mtnav.errors import OptionError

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
    rewards: RewardConfig = field(default_factory=RewardConfig)
    memory: MemoryConfig = field(default_factory=MemoryConfig)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise OptionError(f"TaskConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.collisions not in COLLISIONS:
            raise OptionError(f"TaskConfig.collisions must be one of {COLLISIONS}, got {self.collisions!r}")
        if self.goals not in GOAL_DRAWS:
            raise OptionError(f"TaskConfig.goals must be one of {GOAL_DRAWS}, got {self.goals!r}")
        for name in ("max_steps_train", "max_steps_eval", "max_steps_eval_living_room"):
            if int(getattr(self, name)) < 1:
                raise OptionError(f"TaskConfig.{name} must be >= 1, got {getattr(self, name)}")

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
