"""A trained (or freshly built) policy as an evaluation ``Agent``: ``mtnav eval --agent CHECKPOINT``.

Importing this module registers the ``mtnav-model`` checkpoint format with the evaluation layer. The agent keeps
one LSTM state per environment, clears it where an episode starts, acts by argmax (as the field evaluates) and
keeps the last step's per-thinking activations (mean of each ``XT_c``) for the interpretability analysis. Given
the env's cell table (:meth:`PolicyAgent.read_cells`) it reads maps given as cells, the faster form.

An MT-ZS policy carries its class embeddings in its weights; where the env does not add ``target_embedding`` (an
evaluation env built before the checkpoint was read), the agent looks the target's up itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from mtnav.evaluation.agents import AgentContext
from mtnav.evaluation.checkpoints import register_checkpoint_format
from mtnav.models.checkpoint import FORMAT, load_checkpoint
from mtnav.models.embeddings import class_embeddings_of
from mtnav.models.policy import ThinkingPolicy
from mtnav.speed.path import CellTape
from mtnav.thinking.cells import CELLS, CellInput


def to_tensors(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """The vector env's numpy batch as tensors, without copies where numpy allows (strided maps included)."""
    out = {}
    for key, value in obs.items():
        arr = np.asarray(value)
        out[key] = torch.from_numpy(arr if arr.flags.writeable else arr.copy())
    return out


class PolicyAgent:
    """Drives a ``ThinkingPolicy`` over a batch of environments."""

    def __init__(self, model: ThinkingPolicy, num_envs: int, greedy: bool = True, seed: int = 0,
                 name: str = "model") -> None:
        self.model = model.eval()
        self.name = name
        self.greedy = greedy
        self.hidden = model.initial_state(num_envs)
        self._fresh = torch.ones(num_envs)
        self._gen = torch.Generator().manual_seed(seed)
        self.activations: dict[str, np.ndarray] = {}
        self._class_embeddings = class_embeddings_of(model) if getattr(model.cfg, "zero_shot", False) else None
        self._cell_inputs: dict[str, CellInput] | None = None

    def read_cells(self, table: np.ndarray) -> None:
        """Read maps given as cells of ``table`` (the env's ``image_table``): the thinkings map the table once here
        (the weights are fixed while evaluating) and each step gathers its cells' rows (thinking/cells.py)."""
        with torch.inference_mode():
            project = getattr(self.model, "cell_inputs", None)  # None: a model that does not read the image
            self._cell_inputs = project(torch.from_numpy(np.array(table))) if project is not None else {}

    def reset(self, mask: np.ndarray) -> None:
        """Rows where ``mask`` is true start a new episode: their recurrent state is cleared on the next act."""
        self._fresh = torch.as_tensor(~np.asarray(mask, dtype=bool), dtype=torch.float32)

    @torch.inference_mode()
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        batch = to_tensors(obs)
        if CELLS in batch:
            if self._cell_inputs is None:
                raise ValueError("the observation gives its maps as image_cells: call read_cells(env.image_table) "
                                 "first")
            batch.update(CellTape(self._cell_inputs, defer=False).observe(batch[CELLS]))
        if self._class_embeddings is not None and "target_embedding" not in batch:
            batch["target_embedding"] = self._class_embeddings[batch["target"].long()].float()
        logits, _, self.hidden, extras = self.model(batch, self.hidden, self._fresh)
        self._fresh = torch.ones_like(self._fresh)
        self.activations = {k: v.numpy().copy() for k, v in extras.get("activations", {}).items()}
        if self.greedy:
            return logits.argmax(dim=-1).numpy()
        return torch.multinomial(torch.softmax(logits, -1), 1, generator=self._gen).squeeze(-1).numpy()


def _load(path: Path, payload: dict[str, Any], ctx: AgentContext) -> PolicyAgent:
    model, extra = load_checkpoint(path)
    return PolicyAgent(model, ctx.num_envs, greedy=ctx.greedy, seed=ctx.seed,
                       name=str(extra.get("name", path.stem)))


register_checkpoint_format(FORMAT, _load)
