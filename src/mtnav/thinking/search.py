"""Search thinking: find the target through object association (paper, eq. 2: ST_o = ReLU(ST_i W) ⊙ G_t^p).

Input ``objects`` ``(B, 22, 262)``: one row per class (256 DETR appearance, box/300, confidence, target
indicator). Each row is mapped by one learnable matrix ``W`` (262 -> 49) and ReLU, weighted by its attention
coefficient ``G_t^p[c]``, and the 49 values of row ``c`` are laid out as channel ``c`` of the 7x7 grid (as DOA
does): ``ST_o`` is ``(B, 22, 7, 7)``. Dropout follows.

``G_t^p`` is our small version of DOA's unbiased directed object attention graph (Dang et al., ACM MM 2022):

- **Intrinsic graph** (DOA's IG): a learnable 22x22 matrix, column-softmaxed, whose column ``p`` is a prior
  distribution over the objects worth attending to when the target is ``p`` ("directed": row ≠ column).
  It starts uniform (every entry 1/22, as DOA's).
- **View-adaptive graph** (DOA's VAG, the "unbiased" part): a learned graph alone is biased towards objects
  that are often visible; DOA corrects it with a term computed from what is seen *now*. The query is the
  average-pooled image (512) joined to an embedding of the target (two FC + ReLU), the keys are the object rows
  with a confidence filter (rows under ``search_conf_threshold`` = 0.6, DOA's value, are zeroed); a multi-head
  scaled dot product per object, mixed across heads by a linear layer, softmax over the 22 objects. Keys are
  linear projections, as in standard scaled dot-product attention (DOA puts a ReLU on them): that lets the key
  projection fold into the query, about 16x cheaper at the paper's sizes, which the batch-64 speed target
  needs.
- **Adaptive branch energy distribution** (DOA's ABED): ``G = a_0 IG[:, p] + a_1 VAG`` with
  ``(a_0, a_1) = softmax(w)``, ``w`` learnable and starting at equal shares. ``G`` sums to 1 over objects.

Left out of DOA, as MT does: its separate image-attention branch (UAIA) and action embedding, and the 0.58 x
confidence scaling of the Done logit (an option of the policy, off by default).

MT-ZS (paper, appendix C): a fixed-size class-by-class matrix cannot score a class it was never trained on, so
the intrinsic graph becomes ``softmax(s * cos(e_c, e_p))`` over the 22 classes, ``e`` the classes' and the
target's semantic embeddings and ``s`` a learnable sharpness (initially 5); the target-indicator column of every
object row is replaced by the same cosine similarity, and the VAG query embeds the target's embedding instead of
its one-hot. The class embeddings are a buffer, saved with the model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from mtnav.constants import NUM_CLASSES
from mtnav.contracts import (
    CONFIDENCE_COLUMN, GRID, IMAGE_CHANNELS, OBJECT_ROW_DIM, SEARCH, TARGET_INDICATOR_COLUMN,
)
from mtnav.thinking import cells
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, register_thinking
from mtnav.thinking.dropout import FastDropout
from mtnav.thinking.targets import target_code, target_code_size, target_input

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig

SIMILARITY_SCALE_INIT = 5.0
POOLED = "search_pooled"  # the cell input of the average-pooled map (thinking/cells.py)


class DirectedObjectAttention(nn.Module):
    """``G_t^p``: attention over the 22 object rows given the target (intrinsic + view-adaptive graph)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.zero_shot = cfg.zero_shot
        self.conf_threshold = cfg.search_conf_threshold
        self.heads = cfg.search_heads
        if self.zero_shot:
            self.register_buffer("class_embeddings", torch.zeros(NUM_CLASSES, cfg.embedding_dim))
            self.similarity_scale = nn.Parameter(torch.tensor(SIMILARITY_SCALE_INIT))
        else:
            self.intrinsic_graph = nn.Parameter(torch.full((NUM_CLASSES, NUM_CLASSES), 1.0 / NUM_CLASSES))
        dim = cfg.search_attention_dim
        self.target_embed = nn.Sequential(
            nn.Linear(target_code_size(cfg), cfg.target_hidden), nn.ReLU(),
            nn.Linear(cfg.target_hidden, cfg.search_target_dim), nn.ReLU(),
        )
        self.query = nn.Linear(IMAGE_CHANNELS + cfg.search_target_dim, dim)
        self.key = nn.Linear(OBJECT_ROW_DIM, dim)
        self.head_mix = nn.Linear(self.heads, 1)
        self.branch_logits = nn.Parameter(torch.zeros(2))

    def similarity(self, target: torch.Tensor) -> torch.Tensor:
        """MT-ZS: ``(B, 22)`` cosine similarity of each class's embedding to the (unit) target embedding."""
        return target @ F.normalize(self.class_embeddings, dim=-1).t()

    def intrinsic(self, target: torch.Tensor, similarity: torch.Tensor | None) -> torch.Tensor:
        """``(B, 22)`` prior attention over objects for each sample's target."""
        if similarity is not None:
            return torch.softmax(self.similarity_scale * similarity, dim=-1)
        graph = torch.softmax(self.intrinsic_graph, dim=0)  # column p: a distribution over objects
        return target @ graph.t()  # one-hot rows pick column p

    def view_adaptive(self, pooled: torch.Tensor, objects: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``(B, 22)`` attention from the current view: pooled image ``(B, 512)`` + target query against confident
        objects."""
        batch = objects.shape[0]
        confident = (objects[..., CONFIDENCE_COLUMN] >= self.conf_threshold).to(objects.dtype)  # DOA's filter
        query = torch.relu(self.query(torch.cat((pooled, self.target_embed(target)), dim=-1)))
        per_head = query.shape[-1] // self.heads
        q = query.view(batch, self.heads, per_head)
        # score[b, n, h] = q[b, h] . (W_K x[b, n] + b_K)[h]; folding W_K into the query first costs one
        # 262-d projection per head and sample instead of one D-d key per object.
        key_weight = self.key.weight.view(self.heads, per_head, OBJECT_ROW_DIM)
        folded = torch.bmm(q.transpose(0, 1), key_weight).transpose(0, 1)  # (B, heads, 262), batched over heads
        offset = (q * self.key.bias.view(self.heads, per_head)).sum(-1)  # (B, heads)
        # The filter zeroes an object's row, so it zeroes that row's score: applied to the (B, heads, 22) scores
        # instead of the (B, 22, 262) rows. Heads first: the gradient of `folded` is then a wide matmul
        # (heads x 22 @ 22 x 262) instead of a 262 x 22 @ 22 x heads one, which MKL runs 5-20x slower on a CPU.
        raw = torch.bmm(folded, objects.transpose(1, 2)) * confident[:, None, :]  # (B, heads, 22)
        scores = (raw.transpose(1, 2) + offset[:, None, :]) / per_head**0.5  # (B, 22, heads)
        return torch.softmax(self.head_mix(scores).squeeze(-1), dim=-1)

    def forward(
        self, pooled: torch.Tensor, objects: torch.Tensor, target: torch.Tensor, similarity: torch.Tensor | None
    ) -> torch.Tensor:
        share = torch.softmax(self.branch_logits, dim=0)
        return share[0] * self.intrinsic(target, similarity) + share[1] * self.view_adaptive(pooled, objects, target)


def object_rows_map(linear: nn.Linear, objects: torch.Tensor) -> torch.Tensor:
    """``linear(objects)`` (262 -> 49 on each of the ``(B, 22)`` rows), the matmul taken on detected rows alone.

    A class the state does not detect has a zero detection row (only its target-indicator column may be set),
    and a state detects about 1 class in 10, so on a CPU the dense matmul spends nine tenths of its time (and of
    its weight gradient's) on rows whose product is the bias plus the indicator's column. The same function,
    up to float rounding; dense where a data-dependent shape would hurt (a GPU, ``torch.compile``) and under
    bf16 autocast (whose dense matmul rounds its output)."""
    if objects.device.type != "cpu" or torch.compiler.is_compiling() or torch.is_autocast_enabled("cpu"):
        return linear(objects)
    weight, bias = linear.weight, linear.bias
    detection = objects[..., :TARGET_INDICATOR_COLUMN]
    out = bias + objects[..., TARGET_INDICATOR_COLUMN:] * weight[:, TARGET_INDICATOR_COLUMN]  # (B, 22, 49)
    # rows of non-zero norm: one vectorised pass, 13x faster than ne(0).any(-1); a row whose every value is
    # under 1e-19 may count as zero, which moves its product by less than the bias's float rounding
    hit = (torch.linalg.vector_norm(detection, dim=-1) != 0).view(-1).nonzero().squeeze(1)
    flat = detection.reshape(-1, TARGET_INDICATOR_COLUMN).index_select(0, hit)
    products = flat @ weight[:, :TARGET_INDICATOR_COLUMN].t()
    return out.reshape(-1, out.shape[-1]).index_add(0, hit, products).view(out.shape)


class SearchEncoder(ThinkingEncoder):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(NUM_CLASSES)
        self.cfg = cfg
        self.object_map = nn.Linear(OBJECT_ROW_DIM, GRID * GRID)  # W^ST: one object row -> one 7x7 channel
        self.attention = DirectedObjectAttention(cfg)
        self.dropout = FastDropout(cfg.dropout)
        self.image = cells.PooledImage(POOLED)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        objects = obs["objects"]
        target = target_code(obs, self.cfg)
        similarity = None
        if self.cfg.zero_shot:
            similarity = self.attention.similarity(target)
            objects = torch.cat((objects[..., :TARGET_INDICATOR_COLUMN], similarity[..., None]), dim=-1)
        pooled = self.image.read(obs)
        weights = self.attention(pooled, objects, target, similarity)  # (B, 22)
        rows = torch.relu(object_rows_map(self.object_map, objects)) * weights[..., None]  # (B, 22, 49)
        return self.dropout(rows.view(-1, NUM_CLASSES, GRID, GRID))


@register_thinking
class Search(Thinking):
    spec = SEARCH

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return (
            InputSpec("objects", (NUM_CLASSES, OBJECT_ROW_DIM)),
            InputSpec("image", (IMAGE_CHANNELS, GRID, GRID)),
            target_input(cfg),
        )

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return SearchEncoder(cfg)
