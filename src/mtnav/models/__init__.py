"""Models assembled from thinkings: config, presets, the policy, baselines, MT-ZS, checkpoints.

The config and the presets (exported here) do not import torch, so a command line or a config file reads them
cheaply; the networks live in their modules: ``mtnav.models.policy`` (``ThinkingPolicy``, ``build_policy``),
``mtnav.models.checkpoint``, ``mtnav.models.zeroshot``.
"""

from mtnav.config.model import ConfigError, ModelConfig, parse_overrides
from mtnav.config.model_presets import preset_config, preset_names

__all__ = ["ConfigError", "ModelConfig", "parse_overrides", "preset_config", "preset_names"]
