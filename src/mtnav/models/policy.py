"""The assembled actor-critic: thinkings -> MTC (optional) -> [·]_LN -> W_G -> LSTM -> actor / critic.

Per step (paper, "MTC" and "Policy Learning"):

1. every thinking of the config encodes the observation into ``XT_o`` ``(N, C_x, 7, 7)``;
2. MTC re-weights each into ``XT_c`` (or ``XT_c = XT_o`` with ``mtc=false``);
3. ``G = ReLU(W_G [IT_c, ST_c, ...]_LN + b_G)``: at each of the 49 cells the thinkings' channels are
   concatenated, layer-normalised over channels, and mapped by a 1x1 convolution ``W_G`` to
   ``fusion_channels`` (64); the 7x7x64 map is flattened cell-major to 3136;
4. an LSTM (2 layers of 512), then the actor (512 -> 6 logits) and the critic (512 -> 64 -> ReLU -> 1; the
   peers omit the ReLU, which makes their two layers one linear map: ``critic_relu=false``).

``forward(obs, hidden, masks) -> (logits, value, hidden, extras)``. ``obs`` tensors have a leading axis of
N = T * B (T time steps of B environments, time-major); ``hidden`` is ``(h, c)``, each ``(layers, B, hidden)``;
``masks`` ``(N,)`` or ``(T, B)`` is 0 where an episode starts (the state is reset before that step), 1
elsewhere, ``None`` for all ones. ``extras["activations"]`` maps each thinking to the per-sample mean of its
``XT_c`` ``(N,)`` — the quantity the paper plots in its interpretability figure — and
``extras["thinking_outputs"]`` to ``XT_c`` itself.
"""

from __future__ import annotations

import torch
from torch import nn

from mtnav.constants import DONE, NUM_ACTIONS
from mtnav.contracts import CONFIDENCE_COLUMN, GRID, OBJECTS_SHAPE, TARGET_INDICATOR_COLUMN
from mtnav.config.model import ConfigError, ModelConfig
from mtnav.models.recurrent import StackedLSTM, State
from mtnav.thinking import InputSpec, MultipleThinkingCollaboration, get_thinking
from mtnav.thinking.cells import CELLS, CellInput, cell_inputs

Extras = dict[str, dict[str, torch.Tensor]]


class ThinkingPolicy(nn.Module):
    def __init__(self, cfg: ModelConfig, class_embeddings: torch.Tensor | None = None) -> None:
        super().__init__()
        if cfg.agent != "thinking":
            raise ConfigError(f"ThinkingPolicy builds agent='thinking' configs, got agent={cfg.agent!r}")
        self.cfg = cfg
        self.thinking_names: tuple[str, ...] = cfg.thinkings
        self.encoders = nn.ModuleDict({name: get_thinking(name).build_encoder(cfg) for name in cfg.thinkings})
        channels = [enc.out_channels for enc in self.encoders.values()]
        self.collaboration = MultipleThinkingCollaboration(channels, cfg.mtc_hidden) if cfg.mtc else None
        self.fusion_norm = nn.LayerNorm(sum(channels))
        self.fusion = nn.Linear(sum(channels), cfg.fusion_channels)  # W_G: a 1x1 conv over the 49 cells
        self.lstm = StackedLSTM(GRID * GRID * cfg.fusion_channels, cfg.lstm_hidden, cfg.lstm_layers)
        self.actor = nn.Linear(cfg.lstm_hidden, NUM_ACTIONS)
        self.critic = nn.Sequential(
            nn.Linear(cfg.lstm_hidden, cfg.critic_hidden), nn.ReLU() if cfg.critic_relu else nn.Identity(),
            nn.Linear(cfg.critic_hidden, 1),
        )
        nn.init.orthogonal_(self.actor.weight, gain=0.01)  # near-uniform initial policy
        nn.init.zeros_(self.actor.bias)
        self.required_inputs = self._collect_inputs()
        if cfg.zero_shot:
            self._set_class_embeddings(class_embeddings)

    # ----------------------------------------------------------------------------------------------- inputs
    def _collect_inputs(self) -> dict[str, tuple[InputSpec, str]]:
        """Every observation key the model reads -> (its spec, the first thinking that reads it)."""
        found: dict[str, tuple[InputSpec, str]] = {}
        for name in self.thinking_names:
            for spec in get_thinking(name).inputs(self.cfg):
                found.setdefault(spec.key, (spec, name))
        if self.cfg.gates_done:
            found.setdefault("objects", (InputSpec("objects", OBJECTS_SHAPE), "done_gate"))
        return found

    def _set_class_embeddings(self, class_embeddings: torch.Tensor | None) -> None:
        if class_embeddings is None:
            from mtnav.models.embeddings import class_embedding_matrix

            class_embeddings = class_embedding_matrix(self.cfg.embeddings, self.cfg.embedding_dim)
        for module in self.modules():
            buffer = getattr(module, "class_embeddings", None)
            if isinstance(buffer, torch.Tensor):
                if tuple(class_embeddings.shape) != tuple(buffer.shape):
                    raise ConfigError(
                        f"class embeddings have shape {tuple(class_embeddings.shape)}, the model wants "
                        f"{tuple(buffer.shape)} (model option 'embedding_dim')"
                    )
                buffer.copy_(class_embeddings)

    def cell_inputs(self, table: torch.Tensor) -> dict[str, CellInput]:
        """What the thinkings map the cell table ``(R, 512)`` to, to read maps given as ``image_cells``
        (:mod:`mtnav.thinking.cells`): a :class:`~mtnav.thinking.cells.CellTape` reads it for each step's cells.
        Compute it again after each weight update (it holds projections by the current weights)."""
        return cell_inputs(self.encoders.values(), table)

    def check_observation(self, obs: dict[str, torch.Tensor]) -> None:
        missing = [key for key in self.required_inputs if key not in obs and not (key == "image" and CELLS in obs)]
        if missing:
            who = ", ".join(f"{k!r} (read by {self.required_inputs[k][1]})" for k in missing)
            added = self.cfg.sensors()
            hint = f"; build its env with sensors={list(added)} (ModelConfig.sensors())" if added else ""
            raise KeyError(f"observation lacks {who}{hint}")

    # ---------------------------------------------------------------------------------------------- forward
    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> State:
        return self.lstm.initial_state(batch_size, device)

    def think(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``XT_c`` of every thinking, ``(N, C_x, 7, 7)``, in config order."""
        outputs = [encoder(obs) for encoder in self.encoders.values()]
        if self.collaboration is not None:
            outputs = self.collaboration(outputs)
        return dict(zip(self.thinking_names, outputs))

    def fuse(self, thoughts: dict[str, torch.Tensor]) -> torch.Tensor:
        """``G``, flattened cell-major: ``(N, 49 * fusion_channels)``."""
        cells = torch.cat([t.permute(0, 2, 3, 1) for t in thoughts.values()], dim=-1)  # (N, 7, 7, C)
        fused = torch.relu(self.fusion(self.fusion_norm(cells)))
        return fused.reshape(fused.shape[0], -1)

    def forward(
        self, obs: dict[str, torch.Tensor], hidden: State, masks: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, State, Extras]:
        self.check_observation(obs)
        thoughts = self.think(obs)
        features = self.fuse(thoughts)
        n, batch = features.shape[0], hidden[0].shape[1]
        if n % batch:
            raise ValueError(f"observation batch {n} is not a multiple of the hidden state's batch {batch}")
        if masks is None:
            masks = torch.ones(n, device=features.device)
        out, hidden = self.lstm(features.view(n // batch, batch, -1), hidden, masks.reshape(n // batch, batch))
        out = out.reshape(n, -1)
        logits = self.actor(out)
        if self.cfg.gates_done:
            logits = self._gate_done(logits, obs["objects"])
        value = self.critic(out).squeeze(-1)
        extras = {
            "activations": {name: t.mean((1, 2, 3)) for name, t in thoughts.items()},
            "thinking_outputs": thoughts,
        }
        return logits, value, hidden, extras

    def _gate_done(self, logits: torch.Tensor, objects: torch.Tensor) -> torch.Tensor:
        """The authors' release (not in the paper): the Done logit times ``scale x c`` (``done_gate=release``; a
        logit of 0, not -inf, when the target is not detected) or times ``1 + scale x c`` (``boost``), where c is
        the target class's detection confidence in the observation (0 when undetected); for a zero-shot model, its
        own target signal, the largest confidence x similarity to the target.

        It is the only place where the release's intuition-only Baseline learns which object it is after; it
        applies to every model of a comparison alike.
        """
        # MT's indicator is a one-hot; a zero-shot model's holds each class's similarity to the target (mtnav.env.
        # zeroshot), of which only the positive part is a signal of the target
        confidence = (objects[..., CONFIDENCE_COLUMN] * objects[..., TARGET_INDICATOR_COLUMN].clamp(min=0)).amax(-1)
        factor = self.cfg.done_logit_scale * confidence.to(logits.dtype)
        if self.cfg.done_gate == "boost":
            factor = 1.0 + factor
        return torch.cat((logits[:, :DONE], logits[:, DONE:] * factor[:, None]), dim=-1)


def build_policy(cfg: ModelConfig, class_embeddings: torch.Tensor | None = None) -> nn.Module:
    """The model a config describes: a :class:`ThinkingPolicy`, or the Random baseline."""
    if cfg.agent == "random":
        from mtnav.models.baselines import RandomPolicy

        return RandomPolicy(cfg)
    return ThinkingPolicy(cfg, class_embeddings)
