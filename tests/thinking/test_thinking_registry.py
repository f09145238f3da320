"""The thinking protocol: the five are registered with their reward terms and metrics; a sixth is one class."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from mtnav.models import preset_config
from mtnav.models.policy import build_policy
from mtnav.models.observation import dummy_observation
from mtnav.contracts import option_owner, thinking_spec
from mtnav.config.model import ConfigError
from mtnav.thinking import (
    PAPER_THINKINGS,
    InputSpec,
    Option,
    Thinking,
    ThinkingEncoder,
    get_thinking,
    register_thinking,
    registered_thinkings,
    tile,
)


def test_the_five_thinkings_declare_reward_terms_and_metrics() -> None:
    assert set(PAPER_THINKINGS) <= set(registered_thinkings())
    declared = {n: (get_thinking(n).reward_term, get_thinking(n).metric) for n in PAPER_THINKINGS}
    assert declared == {
        "intuition": (None, None),
        "search": ("search", "ssr"),
        "navigation": ("navigation", "nsnpl"),
        "exploration": ("exploration", "rep"),
        "obstacle": ("obstacle", "cp"),
    }


def test_inputs_follow_the_observation_contract() -> None:
    cfg = preset_config("small")
    keys = {n: [s.key for s in get_thinking(n).inputs(cfg)] for n in PAPER_THINKINGS}
    assert keys["intuition"] == ["image"]
    assert keys["search"] == ["objects", "image", "target"]
    assert keys["navigation"] == ["tomg", "tomg_count", "pose", "target"]
    assert keys["exploration"] == ["history", "history_count", "pose"]
    assert keys["obstacle"] == ["obstacles", "obstacle_count", "pose"]
    zs = preset_config("mt_zs", ["size=small"])
    assert get_thinking("search").inputs(zs)[2] == InputSpec("target_embedding", (300,))


def test_unknown_thinking_is_named() -> None:
    with pytest.raises(ValueError, match="unknown thinking 'intution'.*intuition"):
        get_thinking("intution")


class CollisionEncoder(ThinkingEncoder):
    def __init__(self, channels: int = 4) -> None:
        super().__init__(channels)
        self.fc = nn.Linear(1, channels)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return tile(torch.relu(self.fc(obs["last_action_success"])))


@register_thinking
class Collision(Thinking):
    name = "collision_test"
    options = (Option("collision_test_channels", 4, "width of its encoder"),)

    def inputs(self, cfg):
        return (InputSpec("last_action_success", (1,)),)

    def build_encoder(self, cfg):
        return CollisionEncoder(cfg.collision_test_channels)


def test_a_sixth_thinking_is_one_registration() -> None:
    cfg = preset_config("small", ["thinkings=intuition,search,collision_test"])
    model = build_policy(cfg).eval()
    assert list(model.encoders) == ["intuition", "search", "collision_test"]
    assert model.collaboration is not None and model.collaboration.channels == [16, 22, 4]
    assert cfg.reward_terms() == ("search",)
    o = dummy_observation(2)
    logits, value, _, extras = model(o, model.initial_state(2))
    assert logits.shape == (2, 6) and extras["thinking_outputs"]["collision_test"].shape == (2, 4, 7, 7)
    missing = {k: v for k, v in o.items() if k != "last_action_success"}
    with pytest.raises(KeyError, match="'last_action_success' \\(read by collision_test\\)"):
        model(missing, model.initial_state(2))


def test_each_thinking_owns_its_options() -> None:
    owners = {"tamsa_norm": "navigation", "navigation_channels": "navigation", "intuition_target": "intuition",
              "intuition_channels": "intuition", "search_heads": "search", "exploration_channels": "exploration",
              "obstacle_channels": "obstacle", "collision_test_channels": "collision_test"}
    assert {name: option_owner(name) for name in owners} == owners
    assert option_owner("lstm_hidden") is None  # every model's, no thinking's
    assert [o.name for o in thinking_spec("collision_test").options] == ["collision_test_channels"]


def test_a_sixth_thinkings_options_are_model_options() -> None:
    cfg = preset_config("small", ["thinkings=intuition,collision_test", "rma=off", "collision_test_channels=6"])
    assert cfg.collision_test_channels == 6 and cfg.to_dict()["collision_test_channels"] == 6
    assert build_policy(cfg).encoders["collision_test"].out_channels == 6
    assert type(cfg).from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="'collision_test_channels' must be positive"):
        cfg.replace(collision_test_channels=0)
    with pytest.raises(ConfigError, match="'collision_test_channels' belongs to thinking 'collision_test', which thinkings"):
        preset_config("small", ["collision_test_channels=8"])
    assert "collision_test_channels" not in preset_config("small").to_dict()  # other models do not carry it
    with pytest.raises(ConfigError, match="'options.collision_test.collision_test_channels': Value 'wide' of type 'str' could not be converted to Integer"):
        preset_config("small", ["collision_test_channels=wide"])


def test_registration_refuses_a_clash_and_a_bad_reward_term() -> None:
    with pytest.raises(ValueError, match="already registered"):

        @register_thinking
        class Other(Thinking):  # noqa: F841
            name = "search"

            def inputs(self, cfg):
                return ()

            def build_encoder(self, cfg):
                return CollisionEncoder()

    with pytest.raises(ValueError, match="option 'tamsa_norm' is already declared by thinking 'navigation'"):

        @register_thinking
        class Greedy(Thinking):  # noqa: F841
            name = "greedy_test"
            options = (Option("tamsa_norm", "none"),)

            def inputs(self, cfg):
                return ()

            def build_encoder(self, cfg):
                return CollisionEncoder()

    with pytest.raises(ValueError, match="reward_term 'speed'"):

        @register_thinking
        class Fast(Thinking):  # noqa: F841
            name = "fast_test"
            reward_term = "speed"

            def inputs(self, cfg):
                return ()

            def build_encoder(self, cfg):
                return CollisionEncoder()


def test_the_papers_five_thinkings_are_announced_as_plugins_are():
    """pyproject.toml announces the paper's five in the plug-in group, each by the module that registers it."""
    import importlib
    import tomllib
    from pathlib import Path

    from mtnav.contracts import ENTRY_POINT_GROUP, PAPER_THINKINGS
    from mtnav.thinking import get_thinking

    project = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())
    group = project["project"]["entry-points"][ENTRY_POINT_GROUP]
    assert sorted(group) == sorted(PAPER_THINKINGS)
    for name, module in group.items():
        registered = get_thinking(name)
        assert type(registered).__module__ == module == importlib.import_module(module).__name__


def test_a_source_tree_without_entry_points_still_registers_the_five():
    """Run from a source tree that was never installed (no entry points at all): the five are imported by name."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import importlib.metadata as m; m.entry_points = lambda **kw: []; "
            "from mtnav.thinking import registered_thinkings; print(sorted(registered_thinkings()))")
    src = str(Path(__file__).resolve().parents[2] / "src")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": src, "PATH": ""})
    assert out.stdout.strip() == str(sorted(["exploration", "intuition", "navigation", "obstacle", "search"]))
