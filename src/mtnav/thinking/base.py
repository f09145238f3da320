"""The unit a researcher adds: a *thinking* is one meta-ability (MAD paradigm, paper section 3).

A thinking declares what it reads from the observation (keys with shapes), builds the encoder that turns those
inputs into its output ``XT_o`` — always a channel block over the 7x7 grid, ``(B, C_x, 7, 7)``, so that MTC and
fusion treat every thinking alike — and names the meta-ability reward term and metric that belong to it, and the
model options it owns. An input the env does not give yet is an added sensor (:mod:`mtnav.contracts.sensors`)
that the thinking lists in ``sensors``: every env its model runs in then gives it. Those facts are its
:class:`~mtnav.contracts.ThinkingSpec` (torch-free, so configs read it without torch): the paper's five are
declared in :mod:`mtnav.contracts.thinkings`, a new one gets its spec from its class attributes. A model is assembled from the thinkings named in its config; adding a sixth one is one new
module with one ``@register_thinking`` class, imported before the model is built.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import torch
from torch import nn

from mtnav.contracts import (GRID, POSE_WIDTH, EpisodeMetric, Option, RewardTerm, Sensor, ThinkingSpec,
                             register_metric, register_reward_term, register_sensor, register_spec, thinking_spec)

if TYPE_CHECKING:  # the config imports this module, never the other way round at run time
    from mtnav.config.model import ModelConfig


@dataclass(frozen=True)
class InputSpec:
    """One observation key a thinking reads; ``shape`` excludes the batch axis, a str names a memory capacity."""

    key: str
    shape: tuple[int | str, ...]
    dtype: str = "float32"

    @classmethod
    def of(cls, sensor: Sensor) -> InputSpec:
        """The input a registered sensor gives."""
        return cls(sensor.name, tuple(sensor.shape), sensor.dtype)


def memory_inputs(key: str, count_key: str, capacity: str, width: int) -> tuple[InputSpec, ...]:
    """A memory's rows ``(capacity, width)``, its count of valid rows and the pose its nodes are re-centred on."""
    return InputSpec(key, (capacity, width)), InputSpec(count_key, (), "int64"), InputSpec("pose", (POSE_WIDTH,))


class ThinkingEncoder(nn.Module):
    """An encoder from the batched observation dict to ``XT_o`` of shape ``(B, out_channels, 7, 7)``."""

    out_channels: int

    def __init__(self, out_channels: int) -> None:
        super().__init__()
        self.out_channels = int(out_channels)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement forward(obs)")


class Thinking(ABC):
    """A meta-ability: its name, inputs, encoder, reward term, metric and options.

    Set ``spec`` to a :class:`ThinkingSpec`, or the class attributes below, from which registration makes one;
    either way the attributes are the spec's after registration. ``options`` become model options
    (``key=value``, ``cfg.<name>``) with their defaults.
    """

    spec: ClassVar[ThinkingSpec | None] = None
    name: ClassVar[str]
    reward_term: ClassVar[str | None] = None  # key of the env's reward config (None: no meta-ability reward)
    metric: ClassVar[str | None] = None  # the meta-ability metric that judges it (None: none)
    summary: ClassVar[str] = ""  # one line for `mtnav model summary`
    options: ClassVar[tuple[Option, ...]] = ()
    reward: ClassVar[RewardTerm | None] = None  # a reward of its own (then reward_term is its name)
    episode_metric: ClassVar[EpisodeMetric | None] = None  # a metric of its own (then metric is its name)
    sensors: ClassVar[tuple[Sensor | str, ...]] = ()  # inputs the env must add for it (Sensor: registered here)

    @abstractmethod
    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        """The observation keys this thinking reads under ``cfg`` (MT-ZS swaps the target index for its embedding)."""

    @abstractmethod
    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        """A fresh encoder producing this thinking's ``XT_o``."""


_REGISTRY: dict[str, Thinking] = {}


def register_thinking(cls: type[Thinking]) -> type[Thinking]:
    """Class decorator: make a thinking (its spec and its encoder, its own reward term and metric if it brings
    them) available to configs under its name."""
    if cls.reward is not None:
        cls.reward_term = register_reward_term(cls.reward).name
    if cls.episode_metric is not None:
        cls.metric = register_metric(cls.episode_metric).name
    sensors = tuple(register_sensor(s).name if isinstance(s, Sensor) else s for s in cls.sensors)
    spec = cls.__dict__.get("spec") or ThinkingSpec(
        name=getattr(cls, "name", None), reward_term=cls.reward_term, metric=cls.metric, summary=cls.summary,
        options=tuple(cls.options), sensors=sensors)
    if not isinstance(spec.name, str) or not spec.name.isidentifier():
        raise ValueError(f"a thinking needs a `name` that is an identifier, got {spec.name!r} on {cls.__name__}")
    known = _REGISTRY.get(spec.name)
    if known is not None and type(known) is not cls:
        raise ValueError(f"a thinking named {spec.name!r} is already registered ({type(known).__name__})")
    register_spec(spec)
    cls.spec = spec
    cls.name, cls.reward_term, cls.metric, cls.summary, cls.options, cls.sensors = (
        spec.name, spec.reward_term, spec.metric, spec.summary, spec.options, spec.sensors)
    _REGISTRY[spec.name] = cls()
    return cls


def get_thinking(name: str) -> Thinking:
    """The registered thinking called ``name``; an unknown name is an error that lists the known ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        thinking_spec(name)  # an unknown name: the error lists the known ones
        raise ValueError(f"thinking {name!r} has a spec but no encoder: import the module that registers it "
                         "with @register_thinking") from None


def registered_thinkings() -> tuple[str, ...]:
    """Names of every registered thinking, in registration order."""
    return tuple(_REGISTRY)


def tile(vector: torch.Tensor) -> torch.Tensor:
    """``(B, C)`` -> ``(B, C, 7, 7)``: a vector thinking spread over the grid (a view, no copy)."""
    return vector[:, :, None, None].expand(-1, -1, GRID, GRID)
