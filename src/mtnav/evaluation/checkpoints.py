"""Turning a checkpoint file into an ``Agent``, through a registry keyed by the checkpoint's format tag.

A checkpoint is a ``torch.save`` of a dict with a ``"format"`` string (e.g. ``"mtnav-model"``); it is read with
``torch.load(weights_only=True)``, which refuses to run code from a file. The package that defines a format
registers a loader with :func:`register_checkpoint_format` when it is imported; the modules named in
``LOADER_MODULES`` are imported on demand, so ``mtnav eval --agent PATH`` finds the model's loader without this
module knowing the model. A file that is missing, unreadable or of a format nobody registered is a clear error.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mtnav.errors import CheckpointError, MissingFileError, OptionError
from mtnav.evaluation.agents import Agent, AgentContext

AgentLoader = Callable[[Path, dict[str, Any], AgentContext], Agent]
LOADER_MODULES: tuple[str, ...] = ("mtnav.evaluation.policy_agent",)  # modules that register checkpoint formats
_LOADERS: dict[str, AgentLoader] = {}


def register_checkpoint_format(format_tag: str, loader: AgentLoader) -> None:
    """Make ``loader(path, payload, ctx) -> Agent`` the reader of checkpoints whose ``format`` is ``format_tag``."""
    if not isinstance(format_tag, str) or not format_tag:
        raise ValueError("a checkpoint format tag must be a non-empty string")
    _LOADERS[format_tag] = loader


def _import_loader_modules() -> None:
    for name in LOADER_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            if not (e.name and name.startswith(e.name)):
                raise  # the module exists but one of its imports is missing: say so


def read_payload(path: Path) -> dict[str, Any]:
    """The checkpoint's dict, loaded safely; errors name the file."""
    if path.is_dir():
        best = path / "checkpoints" / "best.pt"
        if (path / "config.yaml").is_file() or best.is_file():
            hint = f"give its best-on-val checkpoint, --agent {best}" if best.is_file() else \
                f"it has no {Path('checkpoints') / 'best.pt'} yet (its training has not validated)"
            raise OptionError(f"--agent {path}: is a run folder, not a checkpoint file; {hint}")
        raise OptionError(f"--agent {path}: is a folder, not a checkpoint file (or use 'random' or 'oracle')")
    if not path.is_file():
        raise MissingFileError(f"--agent {path}: no such checkpoint file (or use 'random' or 'oracle')")
    import torch

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        raise CheckpointError(f"--agent {path}: not a readable checkpoint ({type(e).__name__})") from None
    if not isinstance(payload, dict) or not isinstance(payload.get("format"), str):
        raise CheckpointError(f"--agent {path}: not an mtnav checkpoint (no 'format' tag)")
    return payload


def load_checkpoint_agent(path: str | Path, ctx: AgentContext) -> Agent:
    """The agent a checkpoint describes, built by the loader registered for its format."""
    path = Path(path)
    payload = read_payload(path)
    fmt = payload["format"]
    _import_loader_modules()
    loader = _LOADERS.get(fmt)
    if loader is None:
        known = ", ".join(sorted(_LOADERS)) or "none registered in this install"
        raise CheckpointError(f"--agent {path}: checkpoint format {fmt!r} has no agent loader (known: {known})")
    agent = loader(path, payload, ctx)
    if not isinstance(agent, Agent):
        raise TypeError(f"the loader of checkpoint format {fmt!r} returned {type(agent).__name__}, not an Agent")
    return agent
