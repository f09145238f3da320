"""``mtnav model summary``: what a preset builds — its thinkings, the parameters of each part, one forward pass.

The printed table is for people; the last line is one JSON object for scripts, with at least ``parameters`` (the
total), ``thinkings`` (their names, in model order), ``inputs`` (every observation key the model reads, with the
part that reads it first) and ``config`` (the full model config), so anyone can see what a model is given.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Mapping
from typing import Any

import torch
from torch import nn

from mtnav.constants import NUM_CLASSES
from mtnav.config.model import ModelConfig
from mtnav.models.embeddings import class_embeddings_of
from mtnav.models.observation import dummy_observation
from mtnav.models.policy import ThinkingPolicy, build_policy
from mtnav.config.model_presets import preset_config
from mtnav.thinking import get_thinking


def count_parameters(module: nn.Module | None) -> int:
    return 0 if module is None else sum(p.numel() for p in module.parameters())


def model_parts(model: nn.Module) -> dict[str, int]:
    """Parameter count of each part of a model, in forward order."""
    if not isinstance(model, ThinkingPolicy):
        return {}
    parts = {f"thinking/{name}": count_parameters(enc) for name, enc in model.encoders.items()}
    parts["collaboration (MTC)"] = count_parameters(model.collaboration)
    parts["fusion ([.]_LN + W_G)"] = count_parameters(model.fusion_norm) + count_parameters(model.fusion)
    parts["lstm"] = count_parameters(model.lstm)
    parts["actor"] = count_parameters(model.actor)
    parts["critic"] = count_parameters(model.critic)
    return parts


def _build_for_summary(cfg: ModelConfig) -> tuple[nn.Module, str | None]:
    """The model; a zero-shot config without an embedding source gets seeded placeholder class embeddings."""
    if cfg.zero_shot and not cfg.embeddings:
        fake = torch.randn(NUM_CLASSES, cfg.embedding_dim, generator=torch.Generator().manual_seed(0))
        note = "class embeddings: random placeholders (give embeddings=PATH or embeddings=minilm for real ones)"
        return build_policy(cfg, class_embeddings=fake), note
    return build_policy(cfg), None


def model_summary(preset: str, overrides: Iterable[str] | Mapping[str, Any] = (), *, echo: bool = True) -> dict:
    """Build ``preset`` with ``overrides``, print its parts and one dummy forward; return the figures."""
    cfg = preset_config(preset, overrides)
    model, note = _build_for_summary(cfg)
    model.eval()
    parts = model_parts(model)
    total = count_parameters(model)
    obs = dummy_observation(1, target_embeddings=class_embeddings_of(model) if cfg.zero_shot else None,
                            sensors=cfg.sensors())
    hidden = model.initial_state(1)
    with torch.inference_mode():
        model(obs, hidden, torch.ones(1))  # the first call pays one-off allocation costs
        start = time.perf_counter()
        logits, value, _, extras = model(obs, hidden, torch.ones(1))
        forward_ms = (time.perf_counter() - start) * 1000
    shapes = {name: list(t.shape) for name, t in extras["thinking_outputs"].items()}
    lines = [f"mtnav model summary: preset {preset} (size {cfg.size}, agent {cfg.agent})"]
    if cfg.agent == "thinking":
        lines.append(f"thinkings: {', '.join(cfg.thinkings)}; MTC {'on' if cfg.mtc else 'off'}; "
                     f"R_MA {cfg.rma}" + (f" ({_window(cfg.rma_episodes)})" if cfg.rma == "early" else "")
                     + (f": {', '.join(cfg.reward_terms())}" if cfg.rma != "off" else ""))
        if cfg.zero_shot:
            lines.append(f"zero-shot: split {cfg.zs_split}, {cfg.embedding_dim}-d target embeddings")
        if note:
            lines.append(note)
        lines.append(f"{'part':<28}{'parameters':>12}   output XT (batch 1)")
        for part, n in parts.items():
            name = part.removeprefix("thinking/")
            extra = ""
            if part.startswith("thinking/"):
                extra = f"   {tuple(shapes[name])}  {get_thinking(name).summary}"
            lines.append(f"{part:<28}{n:>12,}{extra}")
    inputs = {key: who for key, (_, who) in getattr(model, "required_inputs", {}).items()}
    lines.append(f"{'total':<28}{total:>12,}")
    lines.append("reads: " + (", ".join(f"{k} ({who})" for k, who in inputs.items()) or "nothing (random actions)"))
    lines.append(f"forward (batch 1): logits {tuple(logits.shape)}, value {tuple(value.shape)}, {forward_ms:.1f} ms")
    figures = {
        "preset": preset,
        "size": cfg.size,
        "agent": cfg.agent,
        "thinkings": list(cfg.thinkings),
        "mtc": cfg.mtc,
        "rma": cfg.rma,
        "reward_terms": list(cfg.reward_terms()),
        "sensors": list(cfg.sensors()),  # the inputs its thinkings add to the env's (mtnav.contracts.sensors)
        "zero_shot": cfg.zero_shot,
        "parameters": total,
        "parts": parts,
        "thinking_output_shapes": shapes,
        "lstm_input": model.lstm.cells[0].input_size if isinstance(model, ThinkingPolicy) else 0,
        "logits_shape": list(logits.shape),
        "forward_ms": round(forward_ms, 3),
        "inputs": inputs,
        "config": cfg.to_dict(),
    }
    if echo:
        print("\n".join(lines))
        print(json.dumps(figures, sort_keys=True))
    return figures


def _window(episodes: int) -> str:
    """The early R_MA window in words: fixed, or the paper's share of the run (resolved by the trainer)."""
    return f"first {episodes} episodes" if episodes else "the run's first 1/15, as the paper's 0.2M of 3M episodes"
