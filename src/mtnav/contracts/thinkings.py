"""What each thinking is, without its network: name, reward term, metric, one-line summary and its own options.

A :class:`ThinkingSpec` is the torch-free half of a thinking (the encoder, in :mod:`mtnav.thinking`, is the other),
so that the model config can check names and options, list a thinking's reward term and metric, and read
``key=value`` options without importing torch. Each thinking owns its options: ``navigation`` declares
``tamsa_norm``, ``intuition`` declares ``intuition_target``, and so on; the model config reads and writes them by
name (``cfg.tamsa_norm``, ``tamsa_norm=none``) beside the options every model shares. A sixth thinking declares
its options on its class and :func:`mtnav.thinking.register_thinking` registers its spec here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from mtnav.contracts.plugins import REWARD_TERMS, load_plugins, reward_term
from mtnav.contracts.sensors import added_sensors

EGOCENTRIC_FRAMES: tuple[str, ...] = ("heading", "translation")  # how a memory is re-centred (thinking/geometry)
TAMSA_NORMS: tuple[str, ...] = ("softmax", "none")

OptionValue = bool | int | float | str


@dataclass(frozen=True)
class Option:
    """One model option: its ``key=value`` name, default (which fixes its type), meaning and allowed values.

    Numbers are checked against ``low``/``high`` (inclusive); an int without ``low`` must be positive, as every
    size is. A str with ``choices`` must be one of them.
    """

    name: str
    default: OptionValue
    help: str = ""
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None
    kind: type = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"an option name must be an identifier, got {self.name!r}")
        object.__setattr__(self, "kind", type(self.default))
        if self.kind not in (bool, int, float, str):
            raise ValueError(f"option {self.name!r}: the default must be a bool, int, float or str")
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f"option {self.name!r}: its default {problem}")

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not allowed (the end of a sentence that starts with the option's name), or None."""
        if self.choices and value not in self.choices:
            return f"is {value!r}; choose one of {', '.join(self.choices)}"
        if self.kind is int and self.low is None and self.high is None and value <= 0:
            return f"must be positive, got {value}"
        if self.kind in (int, float) and (self.low is not None or self.high is not None):
            low = -float("inf") if self.low is None else self.low
            high = float("inf") if self.high is None else self.high
            if not low <= value <= high:
                return f"must be in [{low:g}, {high:g}], got {value}"
        return None


# A rule over several options of one thinking: the values by name -> a message naming what is wrong, or None.
OptionCheck = Callable[[Mapping[str, Any]], "str | None"]


@dataclass(frozen=True)
class ThinkingSpec:
    """A thinking's identity: what the config, the trainer (reward term) and the tables (metric) need of it."""

    name: str
    reward_term: str | None = None  # key of the env's reward config (None: no meta-ability reward)
    metric: str | None = None  # the meta-ability metric that judges it (None: none)
    summary: str = ""  # one line for `mtnav model summary`
    options: tuple[Option, ...] = ()
    check: OptionCheck | None = None
    sensors: tuple[str, ...] = ()  # added sensors (mtnav.contracts.sensors) the env must give for it


_SPECS: dict[str, ThinkingSpec] = {}
_OWNER: dict[str, str] = {}  # option name -> the thinking that declares it


def register_spec(spec: ThinkingSpec) -> ThinkingSpec:
    """Make ``spec`` known to configs; registering the same spec again is a no-op, another one of a name an error."""
    if not isinstance(spec.name, str) or not spec.name.isidentifier():
        raise ValueError(f"a thinking needs a `name` that is an identifier, got {spec.name!r}")
    if spec.reward_term is not None and spec.reward_term not in REWARD_TERMS:
        try:
            reward_term(spec.reward_term)
        except ValueError:
            raise ValueError(f"thinking {spec.name!r}: reward_term {spec.reward_term!r} is not one of {REWARD_TERMS} "
                             "nor a registered plug-in term (mtnav.contracts.plugins.register_reward_term)") from None
    try:
        added_sensors(spec.sensors)
    except ValueError as e:
        raise ValueError(f"thinking {spec.name!r}: {e}") from None
    known = _SPECS.get(spec.name)
    if known is not None:
        if known != spec:
            raise ValueError(f"a thinking named {spec.name!r} is already registered")
        return known
    for opt in spec.options:
        owner = _OWNER.get(opt.name)
        if owner is not None:
            raise ValueError(f"thinking {spec.name!r}: option {opt.name!r} is already declared by thinking {owner!r}")
    _SPECS[spec.name] = spec
    _OWNER.update({opt.name: spec.name for opt in spec.options})
    return spec


def thinking_spec(name: str) -> ThinkingSpec:
    """The registered spec called ``name``; an unknown name is an error that lists the known ones."""
    if name not in _SPECS:
        _load_plugins()  # a thinking of another package, announced in the mtnav.thinkings entry points
    try:
        return _SPECS[name]
    except KeyError:
        raise ValueError(f"unknown thinking {name!r}; known thinkings: {', '.join(sorted(_SPECS))} (a thinking of "
                         "another package is found through its `mtnav.thinkings` entry point)") from None


def thinking_specs() -> tuple[ThinkingSpec, ...]:
    """Every registered spec, in registration order (the five of the paper first, then plug-ins)."""
    _load_plugins()
    return tuple(_SPECS.values())


def thinking_options() -> dict[str, Option]:
    """Every thinking's options by name, in registration order."""
    _load_plugins()
    return {opt.name: opt for spec in _SPECS.values() for opt in spec.options}


def option_owner(name: str) -> str | None:
    """The thinking that declares option ``name`` (None: no thinking does)."""
    if name not in _OWNER:
        _load_plugins()
    return _OWNER.get(name)


def _load_plugins() -> None:
    """Thinkings of other packages register themselves on import (``mtnav.thinkings`` entry points; once)."""
    load_plugins()


# ------------------------------------------------------------------------------------------- the paper's five
def _heads_divide_width(values: Mapping[str, Any]) -> str | None:
    dim, heads = values["search_attention_dim"], values["search_heads"]
    if dim % heads:
        return f"model option 'search_attention_dim' ({dim}) must be a multiple of 'search_heads' ({heads})"
    return None


INTUITION = register_spec(ThinkingSpec(
    "intuition", summary="1x1 conv + ReLU on the ResNet-18 map",
    options=(
        Option("intuition_channels", 64, "output channels of the 1x1 convolution"),
        Option("intuition_target", False, "the target code tiled over the 7x7 map beside the image "
                                          "(SAVN/HOZ/DOA's baselines)"),
    ),
))
SEARCH = register_spec(ThinkingSpec(
    "search", reward_term="search", metric="ssr", summary="ReLU(ST_i W) ⊙ G_t^p, DOA's directed object attention",
    options=(
        Option("search_attention_dim", 512, "DOA's cross-attention width"),
        Option("search_heads", 8, "attention heads (must divide search_attention_dim)"),
        Option("search_target_dim", 64, "DOA's target-semantics embedding"),
        Option("search_conf_threshold", 0.6, "DOA's confidence filter on the attention keys", low=0.0, high=1.0),
    ),
    check=_heads_divide_width,
))
NAVIGATION = register_spec(ThinkingSpec(
    "navigation", reward_term="navigation", metric="nsnpl",
    summary="egocentric TOMG, TAMSA (multi-scale TCN attention, target gate)",
    options=(
        Option("navigation_channels", 32, "DAT's navigation embedding"),
        Option("navigation_tcn_channels", 16, "hidden width of each temporal convolution"),
        Option("tamsa_norm", "softmax", "H over the sightings: softmax over the valid nodes (ours) | none (the raw "
                                        "sum, the equation as written)", choices=TAMSA_NORMS),
    ),
))
EXPLORATION = register_spec(ThinkingSpec(
    "exploration", reward_term="exploration", metric="rep",
    summary="egocentric polar pose history, two FC, mean over nodes",
    options=(Option("exploration_channels", 32, "width of F_ET"),),
))
OBSTACLE = register_spec(ThinkingSpec(
    "obstacle", reward_term="obstacle", metric="cp", summary="egocentric polar unreachable cells, two FC, mean over nodes",
    options=(Option("obstacle_channels", 32, "width of F_OT"),),
))
PAPER_THINKINGS: tuple[str, ...] = tuple(s.name for s in (INTUITION, SEARCH, NAVIGATION, EXPLORATION, OBSTACLE))

__all__ = [
    "EGOCENTRIC_FRAMES", "EXPLORATION", "INTUITION", "NAVIGATION", "OBSTACLE", "Option", "OptionCheck",
    "PAPER_THINKINGS", "SEARCH", "TAMSA_NORMS", "ThinkingSpec", "option_owner", "register_spec",
    "thinking_options", "thinking_spec", "thinking_specs",
]
