"""Model config: typed overrides, presets for the paper's ablations, and clear errors for bad ones."""

from __future__ import annotations

import pytest

from mtnav.config.model import ConfigError, ModelConfig, parse_overrides
from mtnav.config.model_presets import SIZES, preset_config, preset_names
from mtnav.thinking import PAPER_THINKINGS


def test_overrides_are_typed() -> None:
    got = parse_overrides(["lstm_hidden=128", "mtc=false", "dropout=0.1", "thinkings=[intuition, search]",
                           "egocentric_frame=translation"])
    assert got == {"lstm_hidden": 128, "mtc": False, "dropout": 0.1, "thinkings": ("intuition", "search"),
                   "egocentric_frame": "translation"}


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("lstm_hiden=128", "unknown model option 'lstm_hiden'"),
        ("lstm_hidden=big", "'lstm_hidden': Value 'big' of type 'str' could not be converted to Integer"),
        ("mtc=maybe", "'mtc': Value 'maybe' is not a valid bool"),
        ("dropout=lots", "'dropout': Value 'lots' of type 'str' could not be converted to Float"),
        ("mtc", "key=value"),
    ],
)
def test_bad_overrides_name_the_option(item: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_overrides([item])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["thinkings=intuition,serch"], "unknown thinking 'serch'"),
        (["thinkings=intuition", "mtc=true", "rma=off"], "mtc=true needs at least two thinkings"),
        (["thinkings=intuition", "mtc=false"], "rma='early' but none of thinkings=\\['intuition'\\]"),
        (["thinkings=search,search"], "names 'search' twice"),
        (["thinkings="], "'thinkings' is empty"),
        (["rma=sometimes"], "'rma' is 'sometimes'"),
        (["zs_split=20/2"], "'zs_split' is '20/2'"),
        (["lstm_hidden=0"], "'lstm_hidden' must be positive"),
        (["dropout=1.0"], "'dropout' must be in"),
        (["search_attention_dim=30", "search_heads=4"], "multiple of 'search_heads'"),
        (["size=huge"], "'size' is 'huge'"),
    ],
)
def test_inconsistent_configs_are_refused(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        preset_config("mt", overrides)


def test_unknown_preset_is_named() -> None:
    with pytest.raises(ConfigError, match="unknown model preset 'mtx'"):
        preset_config("mtx")


def test_paper_preset_matches_the_paper_and_the_defaults() -> None:
    cfg = preset_config("paper")
    assert cfg == ModelConfig()
    assert (cfg.intuition_channels, cfg.fusion_channels, cfg.lstm_hidden, cfg.lstm_layers) == (64, 64, 512, 2)
    assert cfg.thinkings == PAPER_THINKINGS and cfg.mtc and cfg.rma == "early" and cfg.dropout == 0.3
    assert cfg.done_logit_scale == 0.58 and not cfg.intuition_target  # the release's target signal
    assert cfg.egocentric_frame == "translation"  # eq. 3


def test_small_is_the_same_model_at_small_sizes() -> None:
    small = preset_config("small")
    assert small.thinkings == PAPER_THINKINGS and small.size == "small"
    assert all(getattr(small, k) == v for k, v in SIZES["small"].items())
    doa_small = preset_config("doa", ["size=small", "lstm_hidden=64"])
    assert doa_small.intuition_channels == SIZES["small"]["intuition_channels"] and doa_small.lstm_hidden == 64


@pytest.mark.parametrize(
    ("preset", "thinkings", "mtc", "rma"),
    [
        ("it", ("intuition",), False, "off"),
        ("it_st", ("intuition", "search"), True, "early"),
        ("it_st_nt", ("intuition", "search", "navigation"), True, "early"),
        ("it_st_nt_et", ("intuition", "search", "navigation", "exploration"), True, "early"),
        ("mt", PAPER_THINKINGS, True, "early"),
        ("no_mtc", PAPER_THINKINGS, False, "early"),
        ("no_rma", PAPER_THINKINGS, True, "off"),
        ("rma_all", PAPER_THINKINGS, True, "all"),
        ("baseline", ("intuition",), False, "off"),
        ("doa", ("intuition", "search"), False, "off"),
    ],
)
def test_ablation_presets(preset: str, thinkings: tuple[str, ...], mtc: bool, rma: str) -> None:
    cfg = preset_config(preset)
    assert (cfg.thinkings, cfg.mtc, cfg.rma) == (thinkings, mtc, rma)


def test_removing_a_thinking_removes_its_reward_term() -> None:
    assert preset_config("mt").reward_terms() == ("search", "navigation", "exploration", "obstacle")
    assert preset_config("it_st_nt").reward_terms() == ("search", "navigation")
    no_obstacle = preset_config("mt", ["thinkings=intuition,search,navigation,exploration"])
    assert "obstacle" not in no_obstacle.reward_terms() and "cp" not in no_obstacle.metrics()


def test_rma_schedule() -> None:
    early = preset_config("mt", ["rma_episodes=100"])
    assert early.reward_terms_at(99) == early.reward_terms() and early.reward_terms_at(100) == ()
    assert preset_config("rma_all").reward_terms_at(10**9) == preset_config("mt").reward_terms()
    assert preset_config("no_rma").reward_terms_at(0) == ()


def test_every_preset_builds_a_valid_config_and_round_trips_as_a_dict() -> None:
    for name in preset_names():
        cfg = preset_config(name)
        assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="unknown model option\\(s\\) 'colour'"):
        ModelConfig.from_dict({**ModelConfig().to_dict(), "colour": "red"})


# The flat dict a checkpoint of the `paper` preset stored before each thinking declared its own options.
PAPER_CHECKPOINT_CONFIG = {
    "agent": "thinking", "thinkings": ["intuition", "search", "navigation", "exploration", "obstacle"], "mtc": True,
    "rma": "early", "rma_episodes": 200000, "size": "paper", "intuition_channels": 64, "search_attention_dim": 512,
    "search_heads": 8, "search_target_dim": 64, "search_conf_threshold": 0.6, "navigation_channels": 32,
    "navigation_tcn_channels": 16, "target_hidden": 32, "exploration_channels": 32, "obstacle_channels": 32,
    "mtc_hidden": 64, "fusion_channels": 64, "lstm_hidden": 512, "lstm_layers": 2, "critic_hidden": 64,
    "dropout": 0.3, "egocentric_frame": "translation", "done_logit_scale": 0.58, "intuition_target": False,
    "tamsa_norm": "softmax", "critic_relu": True, "zero_shot": False, "zs_split": "18/4", "embeddings": "",
    "embedding_dim": 300,
}


def test_stored_flat_configs_load_and_the_thinkings_options_read_as_attributes() -> None:
    cfg = ModelConfig.from_dict({**PAPER_CHECKPOINT_CONFIG, "tamsa_norm": "none", "intuition_target": True})
    assert cfg == preset_config("paper", ["tamsa_norm=none", "intuition_target=true", "rma_episodes=200000"])
    assert cfg.tamsa_norm == "none" and cfg.intuition_target and cfg.search_heads == 8
    assert set(cfg.to_dict()) == set(PAPER_CHECKPOINT_CONFIG) | {"done_gate"}
    assert ModelConfig.from_dict(PAPER_CHECKPOINT_CONFIG) == ModelConfig(rma_episodes=200_000)
    assert cfg.replace(tamsa_norm="softmax", lstm_hidden=64).to_dict() == {
        **PAPER_CHECKPOINT_CONFIG, "intuition_target": True, "lstm_hidden": 64, "done_gate": "release"}
    with pytest.raises(ConfigError, match="'tamsa_norm' is 'raw'; choose one of softmax, none"):
        preset_config("mt", ["tamsa_norm=raw"])
    with pytest.raises(AttributeError, match="no attribute or model option 'colour'"):
        _ = cfg.colour



def test_a_checkpoint_from_before_the_done_gate_keeps_the_rule_it_was_trained_with() -> None:
    old = ModelConfig.from_stored(PAPER_CHECKPOINT_CONFIG)  # stored before `done_gate` existed
    assert old.done_gate == "boost" and old.rma_episodes == 200_000
    new = ModelConfig.from_stored(ModelConfig().to_dict())
    assert new == ModelConfig() and new.done_gate == "release"
