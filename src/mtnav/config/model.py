"""The model's whole description as one typed, frozen dataclass, and ``key=value`` overrides of it.

One config says which thinkings the model has (the paper's Table 1 is a choice of subset), whether MTC is on,
when the meta-ability reward R_MA is paid (Table 2: ``off``, ``early`` = the first ``rma_episodes`` training
episodes as in the paper, ``all``), the sizes, and the MT-ZS switches. Removing a meta-ability removes its
thinking and, through :meth:`ModelConfig.reward_terms`, its reward term. A checkpoint stores this config (its
flat :meth:`ModelConfig.to_dict`), so it is the contract that rebuilds a saved model.

The fields below are what every model shares; each thinking's own options (``tamsa_norm``, ``intuition_channels``,
...) are declared by the thinking (:mod:`mtnav.contracts.thinkings`) and live in ``options``, read as attributes
(``cfg.tamsa_norm``) and set by name like any other option. The module does not import torch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from mtnav.contracts import (
    EGOCENTRIC_FRAMES, PAPER_THINKINGS, ZS_SPLITS, Option, option_owner, thinking_options, thinking_spec,
)
from mtnav.errors import OptionError
from mtnav.config.options import Tree, dataclass_tree, parse_items

AGENTS: tuple[str, ...] = ("thinking", "random")
RMA_MODES: tuple[str, ...] = ("off", "early", "all")
# How the Done logit is gated by the target's detection confidence c (the authors' release; the paper is silent):
# release: logit x scale x c (0 when the target is not detected); boost: logit x (1 + scale x c), this project's
# earlier rule; off: untouched.
DONE_GATES: tuple[str, ...] = ("release", "boost", "off")
# What a checkpoint written before `done_gate` existed was trained with.
LEGACY_DONE_GATE = "boost"
MAX_WIDTH = 1 << 16  # the largest width, depth or size a model option may take (the paper-size model: 512)


class ConfigError(OptionError):
    """A bad model option; the message names it."""


@dataclass(frozen=True)
class ModelConfig:
    # what the model is
    agent: str = "thinking"  # "thinking": assembled from `thinkings`; "random": uniform actions (a baseline)
    thinkings: tuple[str, ...] = PAPER_THINKINGS
    mtc: bool = True
    rma: str = "early"  # when R_MA is paid: off | early (first rma_episodes) | all
    rma_episodes: int = 0  # the paper's C; 0: the paper's share of the run (0.2M of 3M episodes), set by the trainer
    size: str = "paper"  # the size preset the sizes came from (a label; the values are the truth)
    # sizes shared by the thinkings and the rest of the model (paper preset values)
    target_hidden: int = 32  # hidden width of the target encoders F_E and DOA's target embedding
    mtc_hidden: int = 64
    fusion_channels: int = 64  # W_G as a 1x1 conv; LSTM input = 49 * this = 3136
    lstm_hidden: int = 512
    lstm_layers: int = 2
    critic_hidden: int = 64
    dropout: float = 0.3
    # behaviour
    egocentric_frame: str = "translation"  # translation (the paper's eq. 3) | heading (also rotated; see geometry)
    # How a model with few thinkings learns what it looks for (the Baseline reads only the image otherwise):
    done_gate: str = "release"  # release: Done logit x scale x c, as the authors' release | boost | off (DONE_GATES)
    done_logit_scale: float = 0.58  # the release's 0.58; 0 turns the gate off whatever done_gate says
    critic_relu: bool = True  # critic 512 -> 64 -> ReLU -> 1; false: the peers' two linear layers
    # MT-ZS
    zero_shot: bool = False
    zs_split: str = "18/4"
    embeddings: str = ""  # GloVe .txt / .hdf5 file, or "minilm"; needed to build a zero-shot model
    embedding_dim: int = 300
    # the thinkings' own options as (name, value) pairs, completed with the defaults (see the module doc)
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        given = dict(self.options)
        declared = _options_of(self.thinkings)
        unknown = sorted(set(given) - set(declared))
        if unknown:
            owner = next((option_owner(n) for n in unknown if option_owner(n)), None)
            if owner is not None:
                raise ConfigError(f"model option {unknown[0]!r} belongs to thinking {owner!r}, which thinkings="
                                  f"{list(self.thinkings)} does not name")
            raise ConfigError(_unknown_message(unknown))
        values = {name: given.get(name, opt.default) for name, opt in declared.items()}
        object.__setattr__(self, "options", tuple(values.items()))
        object.__setattr__(self, "_values", values)
        self.validate()

    def __getattr__(self, name: str) -> Any:
        """A thinking's option, e.g. ``cfg.tamsa_norm`` (only called when ``name`` is not a field)."""
        values = self.__dict__.get("_values")
        if values is not None and name in values:
            return values[name]
        opt = None if name.startswith("_") else thinking_options().get(name)
        if opt is not None:  # declared by a thinking registered after this config was made
            return opt.default
        raise AttributeError(f"{type(self).__name__!r} has no attribute or model option {name!r}")

    # ----------------------------------------------------------------------------------------------- checks
    def validate(self) -> None:
        """Refuse inconsistent configs with a message naming the option."""
        _choice("agent", self.agent, AGENTS)
        _choice("rma", self.rma, RMA_MODES)
        _choice("egocentric_frame", self.egocentric_frame, EGOCENTRIC_FRAMES)
        _choice("zs_split", self.zs_split, ZS_SPLITS)
        _choice("done_gate", self.done_gate, DONE_GATES)
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("int", int) and f.name != "rma_episodes" and value <= 0:
                raise ConfigError(f"model option {f.name!r} must be positive, got {value}")
            if f.type in ("int", int) and f.name != "rma_episodes" and value > MAX_WIDTH:
                raise ConfigError(f"model option {f.name!r} must be at most {MAX_WIDTH:,}, got {value:,}")
        if self.rma_episodes < 0:
            raise ConfigError(f"model option 'rma_episodes' must be >= 0, got {self.rma_episodes}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"model option 'dropout' must be in [0, 1), got {self.dropout}")
        if self.done_logit_scale < 0:
            raise ConfigError(f"model option 'done_logit_scale' must be >= 0, got {self.done_logit_scale}")
        self._validate_thinking_options()
        if self.agent == "random":
            return
        if not self.thinkings:
            raise ConfigError("model option 'thinkings' is empty: name at least one thinking")
        seen: set[str] = set()
        for name in self.thinkings:
            try:
                thinking_spec(name)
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

    def _validate_thinking_options(self) -> None:
        """Each option's own rule, then each thinking's rule over its options."""
        values = self._values
        for name, opt in _options_of(self.thinkings).items():
            problem = opt.problem(values[name])
            if problem:
                raise ConfigError(f"model option {name!r} {problem}")
        for name in dict.fromkeys(option_owner(n) for n in values):
            spec = thinking_spec(name)
            problem = spec.check(values) if spec.check is not None else None
            if problem:
                raise ConfigError(problem)

    # ------------------------------------------------------------------------------------------- rewards
    def reward_terms(self) -> tuple[str, ...]:
        """R_MA's parts for this model: the env reward-config keys of its thinkings' meta-ability rewards.

        Whether they are paid in a given episode is :meth:`reward_terms_at`'s answer (``rma`` decides).
        """
        if self.agent == "random":
            return ()
        terms = (thinking_spec(n).reward_term for n in self.thinkings)
        return tuple(t for t in terms if t is not None)

    def reward_terms_at(self, episode: int) -> tuple[str, ...]:
        """The meta-ability reward terms paid in training episode ``episode`` (0-based) by a fixed window; () means
        R_B only. A window left to the run (``rma_episodes=0``) is the trainer's (:func:`mtnav.train.envs.rma_window`)."""
        if self.rma == "off" or (self.rma == "early" and self.rma_episodes and episode >= self.rma_episodes):
            return ()
        return self.reward_terms()

    @property
    def gates_done(self) -> bool:
        """Whether the Done logit is scaled by the target's detection confidence (reads ``objects``)."""
        return self.done_gate != "off" and self.done_logit_scale > 0

    def sensors(self) -> tuple[str, ...]:
        """The added sensors (:mod:`mtnav.contracts.sensors`) its thinkings read: what its envs must give."""
        if self.agent == "random":
            return ()
        return tuple(dict.fromkeys(s for n in self.thinkings for s in thinking_spec(n).sensors))

    def metrics(self) -> tuple[str, ...]:
        """The meta-ability metrics of this model's thinkings."""
        if self.agent == "random":
            return ()
        found = (thinking_spec(n).metric for n in self.thinkings)
        return tuple(m for m in found if m is not None)

    # ----------------------------------------------------------------------------------------- (de)serialise
    @classmethod
    def from_stored(cls, data: Mapping[str, Any]) -> ModelConfig:
        """The config a checkpoint stored (every field present): one written before ``done_gate`` existed keeps
        the rule it was trained with (:data:`LEGACY_DONE_GATE`), and one written before ``rma_episodes`` could be
        left to the run kept its stored window, so both load as they were trained."""
        if "done_gate" not in data:
            data = {**data, "done_gate": LEGACY_DONE_GATE}
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """Every option by name, flat: the shared fields, then the thinkings' options (what checkpoints store)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "options"}
        out.update(self._values)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelConfig:
        """The config of a flat ``{option: value}`` mapping (a checkpoint's, a preset's); unknown keys are errors."""
        shared, own = _split(data)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in shared.items()}, options=tuple(own.items()))

    def replace(self, **changes: Any) -> ModelConfig:
        """A copy with options changed by name, shared or a thinking's."""
        shared, own = _split(changes)
        carried = _options_of(shared.get("thinkings", self.thinkings))  # a thinking dropped drops its options
        kept = {k: v for k, v in self._values.items() if k in carried}
        return dataclasses.replace(self, **shared, options=tuple({**kept, **own}.items()))


def _shared_fields() -> set[str]:
    return {f.name for f in fields(ModelConfig)} - {"options"}


def _options_of(thinkings: Iterable[str]) -> dict[str, Option]:
    """The options a config with ``thinkings`` carries: the paper's five thinkings' (every checkpoint has stored
    them) and those of any other thinking it names."""
    names = set(PAPER_THINKINGS) | set(thinkings)
    return {n: opt for n, opt in _thinking_options().items() if option_owner(n) in names}


def _thinking_options() -> dict[str, Option]:
    """The registered thinkings' options; one that shadows a shared option is a thinking's bug, named here."""
    declared = thinking_options()
    clash = sorted(set(declared) & _shared_fields())
    if clash:
        raise ConfigError(f"thinking {option_owner(clash[0])!r} declares option {clash[0]!r}, which every model "
                          "already has: give it another name")
    return declared


def _split(data: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``{option: value}`` -> (shared fields, thinkings' options); an unknown name is an error."""
    shared_names, own_names = _shared_fields(), _thinking_options()
    if "options" in data:
        raise ConfigError("model option 'options' is not an option: give each thinking's options by name")
    unknown = sorted(set(data) - shared_names - set(own_names))
    if unknown:
        raise ConfigError(_unknown_message(unknown))
    return ({k: v for k, v in data.items() if k in shared_names}, {k: v for k, v in data.items() if k in own_names})


def _unknown_message(unknown: list[str]) -> str:
    return (f"unknown model option(s) {', '.join(map(repr, unknown))} (a thinking's option is known once the module "
            "that registers the thinking is imported)")


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"model option {name!r} is {value!r}; choose one of {', '.join(allowed)}")


# ------------------------------------------------------------------------------------------- the nested view
def model_tree(cfg: ModelConfig) -> tuple[Tree, Tree]:
    """(values, types) of ``cfg`` as a tree: the shared fields, then ``options.<thinking>.<option>`` for every
    registered thinking (a thinking the model does not name shows its defaults, so that naming it and setting its
    options can be one command)."""
    values, kinds = dataclass_tree(cfg, skip=("options",))
    values["options"], kinds["options"] = {}, {}
    for name, opt in _thinking_options().items():
        owner = option_owner(name)
        values["options"].setdefault(owner, {})[name] = cfg._values.get(name, opt.default)
        kinds["options"].setdefault(owner, {})[name] = opt.kind
    return values, kinds


def flat_options(tree: Mapping[str, Any]) -> dict[str, Any]:
    """A model tree (or a part of one) as flat ``{option: value}`` (option names are unique across thinkings)."""
    flat = {k: v for k, v in tree.items() if k != "options"}
    for own in (tree.get("options") or {}).values():
        flat.update(own)
    return flat


def parse_overrides(items: Iterable[str] | Mapping[str, Any], base: ModelConfig | None = None) -> dict[str, Any]:
    """``["lstm_hidden=128", "options.search.search_heads=4"]`` (or a mapping, typed or text) -> typed flat
    ``{option: value}``, read against ``base``'s tree (default: the defaults); errors name the option."""
    values, kinds = model_tree(base or ModelConfig())
    try:
        parsed = parse_items(values, kinds, items, "model option")
    except OptionError as e:
        raise ConfigError(str(e)) from None
    return {path.rpartition(".")[2]: value for path, value in parsed.items()}
