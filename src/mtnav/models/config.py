"""The model's whole description as one typed, frozen dataclass, and ``key=value`` overrides of it.

One config says which thinkings the model has (the paper's Table 1 is a choice of subset), whether MTC is on,
when the meta-ability reward R_MA is paid (Table 2: ``off``, ``early`` = the first ``rma_episodes`` training
episodes as in the paper, ``all``), the sizes, and the MT-ZS switches. Removing a meta-ability removes its
thinking and, through :meth:`ModelConfig.reward_terms`, its reward term. A checkpoint stores this config, so it
is the contract that rebuilds a saved model.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from mtnav.options import typed_value
from mtnav.models.zeroshot import SPLITS as ZS_SPLIT_NAMES
from mtnav.thinking import PAPER_THINKINGS, get_thinking
from mtnav.thinking.geometry import FRAMES

AGENTS: tuple[str, ...] = ("thinking", "random")
RMA_MODES: tuple[str, ...] = ("off", "early", "all")
TAMSA_NORMS: tuple[str, ...] = ("softmax", "none")


class ConfigError(ValueError):
    """A bad model option; the message names it."""


@dataclass(frozen=True)
class ModelConfig:
    # what the model is
    agent: str = "thinking"  # "thinking": assembled from `thinkings`; "random": uniform actions (a baseline)
    thinkings: tuple[str, ...] = PAPER_THINKINGS
    mtc: bool = True
    rma: str = "early"  # when R_MA is paid: off | early (first rma_episodes) | all
    rma_episodes: int = 200_000  # the paper's C: 0.2M of 3M episodes
    size: str = "paper"  # the size preset the sizes came from (a label; the fields below are the truth)
    # sizes (paper preset values)
    intuition_channels: int = 64
    search_attention_dim: int = 512  # DOA's cross-attention width
    search_heads: int = 8
    search_target_dim: int = 64  # DOA's target-semantics embedding
    search_conf_threshold: float = 0.6  # DOA's confidence filter
    navigation_channels: int = 32  # DAT's navigation embedding
    navigation_tcn_channels: int = 16
    target_hidden: int = 32  # hidden width of the target encoders F_E and DOA's target embedding
    exploration_channels: int = 32
    obstacle_channels: int = 32
    mtc_hidden: int = 64
    fusion_channels: int = 64  # W_G as a 1x1 conv; LSTM input = 49 * this = 3136
    lstm_hidden: int = 512
    lstm_layers: int = 2
    critic_hidden: int = 64
    dropout: float = 0.3
    # behaviour
    egocentric_frame: str = "translation"  # translation (the paper's eq. 3) | heading (also rotated; see geometry)
    # How a model with few thinkings learns what it looks for (the Baseline reads only the image otherwise):
    done_logit_scale: float = 0.58  # Done logit x (1 + scale x target confidence), as the authors' release; 0: off
    intuition_target: bool = False  # the target code tiled over the 7x7 map beside the image (SAVN/HOZ/DOA)
    tamsa_norm: str = "softmax"  # H over the sightings: softmax over the valid nodes (ours) | none (the raw sum)
    critic_relu: bool = True  # critic 512 -> 64 -> ReLU -> 1; false: the peers' two linear layers
    # MT-ZS
    zero_shot: bool = False
    zs_split: str = "18/4"
    embeddings: str = ""  # GloVe .txt / .hdf5 file, or "minilm"; needed to build a zero-shot model
    embedding_dim: int = 300

    def __post_init__(self) -> None:
        self.validate()

    # ----------------------------------------------------------------------------------------------- checks
    def validate(self) -> None:
        """Refuse inconsistent configs with a message naming the option."""
        _choice("agent", self.agent, AGENTS)
        _choice("rma", self.rma, RMA_MODES)
        _choice("egocentric_frame", self.egocentric_frame, FRAMES)
        _choice("tamsa_norm", self.tamsa_norm, TAMSA_NORMS)
        _choice("zs_split", self.zs_split, ZS_SPLIT_NAMES)
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("int", int) and f.name != "rma_episodes" and value <= 0:
                raise ConfigError(f"model option {f.name!r} must be positive, got {value}")
        if self.rma_episodes < 0:
            raise ConfigError(f"model option 'rma_episodes' must be >= 0, got {self.rma_episodes}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"model option 'dropout' must be in [0, 1), got {self.dropout}")
        if not 0.0 <= self.search_conf_threshold <= 1.0:
            raise ConfigError(
                f"model option 'search_conf_threshold' must be in [0, 1], got {self.search_conf_threshold}"
            )
        if self.done_logit_scale < 0:
            raise ConfigError(f"model option 'done_logit_scale' must be >= 0, got {self.done_logit_scale}")
        if self.search_attention_dim % self.search_heads:
            raise ConfigError(
                f"model option 'search_attention_dim' ({self.search_attention_dim}) must be a multiple of "
                f"'search_heads' ({self.search_heads})"
            )
        if self.agent == "random":
            return
        if not self.thinkings:
            raise ConfigError("model option 'thinkings' is empty: name at least one thinking")
        seen: set[str] = set()
        for name in self.thinkings:
            try:
                get_thinking(name)
            except ValueError as e:
                raise ConfigError(f"model option 'thinkings': {e}") from None
            if name in seen:
                raise ConfigError(f"model option 'thinkings' names {name!r} twice")
            seen.add(name)
        if self.mtc and len(self.thinkings) < 2:
            raise ConfigError(
                f"mtc=true needs at least two thinkings to collaborate, got thinkings={list(self.thinkings)}; "
                "set mtc=false"
            )
        if self.rma != "off" and not self.reward_terms():
            raise ConfigError(
                f"rma={self.rma!r} but none of thinkings={list(self.thinkings)} has a meta-ability reward; "
                "set rma=off"
            )

    # ------------------------------------------------------------------------------------------- rewards
    def reward_terms(self) -> tuple[str, ...]:
        """R_MA's parts for this model: the env reward-config keys of its thinkings' meta-ability rewards.

        Whether they are paid in a given episode is :meth:`reward_terms_at`'s answer (``rma`` decides).
        """
        if self.agent == "random":
            return ()
        terms = (get_thinking(n).reward_term for n in self.thinkings)
        return tuple(t for t in terms if t is not None)

    def reward_terms_at(self, episode: int) -> tuple[str, ...]:
        """The meta-ability reward terms paid in training episode ``episode`` (0-based); () means R_B only."""
        if self.rma == "off" or (self.rma == "early" and episode >= self.rma_episodes):
            return ()
        return self.reward_terms()

    def metrics(self) -> tuple[str, ...]:
        """The meta-ability metrics of this model's thinkings."""
        if self.agent == "random":
            return ()
        found = (get_thinking(n).metric for n in self.thinkings)
        return tuple(m for m in found if m is not None)

    # ----------------------------------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict[str, Any]:
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown model option(s) {', '.join(map(repr, unknown))}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    def replace(self, **changes: Any) -> ModelConfig:
        return dataclasses.replace(self, **changes)


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"model option {name!r} is {value!r}; choose one of {', '.join(allowed)}")


# ------------------------------------------------------------------------------------------- key=value parsing
def _field_types() -> dict[str, Any]:
    return typing.get_type_hints(ModelConfig)


def parse_value(key: str, text: str) -> Any:
    """Convert the text of ``key=text`` to the option's type; a wrong type is an error naming the option."""
    types_ = _field_types()
    if key not in types_:
        raise ConfigError(f"unknown model option {key!r}; known options: {', '.join(sorted(types_))}")
    return typed_value(types_[key], text, f"model option {key!r}", ConfigError)


def parse_overrides(items: Iterable[str] | Mapping[str, Any]) -> dict[str, Any]:
    """``["lstm_hidden=128", "mtc=false"]`` (or a mapping of already-typed values) -> typed ``{key: value}``."""
    if isinstance(items, Mapping):
        out = {}
        for key, value in items.items():
            if key not in _field_types():
                parse_value(key, "")  # raises the unknown-option error
            out[key] = parse_value(key, value) if isinstance(value, str) else value
        return out
    parsed: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"model options are key=value, got {item!r}")
        parsed[key.strip()] = parse_value(key.strip(), value)
    return parsed
