"""Each thinking's encoder computes the paper's equation: checked against direct references and hand values."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from mtnav.models.observation import dummy_observation
from mtnav.config.model_presets import preset_config
from mtnav.thinking import MultipleThinkingCollaboration, get_thinking
from mtnav.thinking.exploration import polar_history
from mtnav.thinking.geometry import egocentric_xz, polar
from mtnav.thinking.intuition import PointwiseConv
from mtnav.thinking.navigation import TCN_REACH, TCN_SCALES, TemporalScale

CFG = preset_config("small")


def encoder(name: str, cfg=CFG):
    torch.manual_seed(0)
    return get_thinking(name).build_encoder(cfg).eval()


def obs(batch: int = 2, **kw) -> dict[str, torch.Tensor]:
    return dummy_observation(batch, seed=1, **kw)


def test_pointwise_conv_equals_a_1x1_convolution() -> None:
    torch.manual_seed(0)
    conv = PointwiseConv(512, 16)
    x = torch.randn(3, 512, 7, 7)
    reference = F.conv2d(x, conv.weight[:, :, None, None], conv.bias)
    assert torch.allclose(conv(x), reference, atol=1e-5)
    # the compact store's cell-major (channels-last) maps take the one-matmul path: same values, output
    # channels-last too (what the fusion's cell-major concatenation reads without a copy)
    cl = x.contiguous(memory_format=torch.channels_last)
    out = conv(cl)
    assert out.shape == (3, 16, 7, 7) and out.is_contiguous(memory_format=torch.channels_last)
    assert torch.allclose(out, reference, atol=1e-5)
    x.requires_grad_(True)
    cl = x.detach().contiguous(memory_format=torch.channels_last).requires_grad_(True)
    g = torch.randn(3, 16, 7, 7)
    (dw_c, dx_c) = torch.autograd.grad(conv(x), (conv.weight, x), g)
    (dw_l, dx_l) = torch.autograd.grad(conv(cl), (conv.weight, cl), g)
    assert torch.allclose(dw_c, dw_l, rtol=1e-4, atol=1e-4) and torch.allclose(dx_c, dx_l, atol=1e-5)


def test_intuition_is_relu_of_the_pointwise_conv() -> None:
    enc = encoder("intuition")
    o = obs()
    expected = torch.relu(F.conv2d(o["image"], enc.conv.weight[:, :, None, None], enc.conv.bias))
    assert torch.allclose(enc(o), expected, atol=1e-5)
    assert enc(o).shape == (2, CFG.intuition_channels, 7, 7)


# ------------------------------------------------------------------------------------------------------ search
def test_search_output_is_object_rows_times_attention_on_the_grid() -> None:
    enc = encoder("search")
    o = obs()
    out = enc(o)
    weights = enc.attention(o["image"].mean((2, 3)), o["objects"], F.one_hot(o["target"], 22).float(), None)
    rows = torch.relu(enc.object_map(o["objects"])) * weights[..., None]
    assert out.shape == (2, 22, 7, 7)
    assert torch.allclose(out.view(2, 22, 49), rows, atol=1e-6)
    assert torch.allclose(weights.sum(-1), torch.ones(2), atol=1e-6)


def test_intrinsic_graph_row_is_the_column_softmax_for_the_target() -> None:
    att = encoder("search").attention
    with torch.no_grad():
        att.intrinsic_graph.copy_(torch.randn(22, 22))
    target = F.one_hot(torch.tensor([3, 17]), 22).float()
    expected = torch.softmax(att.intrinsic_graph, dim=0)[:, [3, 17]].t()
    assert torch.allclose(att.intrinsic(target, None), expected, atol=1e-6)


def test_intrinsic_graph_starts_uniform_and_branches_equal() -> None:
    att = encoder("search").attention
    prior = att.intrinsic(F.one_hot(torch.tensor([5]), 22).float(), None)
    assert torch.allclose(prior, torch.full((1, 22), 1 / 22))
    assert torch.softmax(att.branch_logits, 0).tolist() == [0.5, 0.5]


def test_view_adaptive_attention_equals_explicit_multihead_keys() -> None:
    att = encoder("search").attention
    o = obs(3)
    target = F.one_hot(o["target"], 22).float()
    got = att.view_adaptive(o["image"].mean((2, 3)), o["objects"], target)
    confident = (o["objects"][..., 260] >= 0.6).float()[..., None]
    keys = att.key(o["objects"] * confident)  # (B, 22, D), explicit
    query = torch.relu(att.query(torch.cat((o["image"].mean((2, 3)), att.target_embed(target)), -1)))
    h, d = att.heads, query.shape[-1] // att.heads
    scores = (query.view(3, 1, h, d) * keys.view(3, 22, h, d)).sum(-1) / d**0.5
    expected = torch.softmax(att.head_mix(scores).squeeze(-1), -1)
    assert torch.allclose(got, expected, atol=1e-5)


def test_confidence_filter_hides_weak_detections_from_the_view_graph() -> None:
    att = encoder("search").attention
    o = obs(1)
    target = F.one_hot(o["target"], 22).float()
    weak = o["objects"].clone()
    weak[0, 4, :260] = 9.0
    weak[0, 4, 260] = 0.59  # under DOA's 0.6 threshold
    strong = weak.clone()
    strong[0, 4, 260] = 0.61
    pooled = o["image"].mean((2, 3))
    base = att.view_adaptive(pooled, o["objects"] * (o["objects"][..., 260:261] >= 0.6), target)
    assert torch.allclose(att.view_adaptive(pooled, weak, target), base, atol=1e-6)
    assert not torch.allclose(att.view_adaptive(pooled, strong, target), base, atol=1e-4)


# -------------------------------------------------------------------------------------------------- navigation
@pytest.mark.parametrize(("kernel", "dilation"), TCN_SCALES)
def test_temporal_scale_equals_a_dilated_conv1d(kernel: int, dilation: int) -> None:
    torch.manual_seed(0)
    scale = TemporalScale(8, kernel, dilation)
    nodes = torch.randn(2, 27, 11)
    got = scale(F.pad(nodes, (0, 0, TCN_REACH, TCN_REACH)))
    weight = scale.taps.weight.view(8, kernel, 11).permute(0, 2, 1)  # (out, in, kernel)
    pad = dilation * (kernel // 2)
    hidden = F.conv1d(nodes.transpose(1, 2), weight, scale.taps.bias, padding=pad, dilation=dilation)
    expected = F.conv1d(torch.relu(hidden), scale.score.weight[:, :, None], scale.score.bias).squeeze(1)
    assert torch.allclose(got, expected, atol=1e-5)


def test_navigation_is_weighted_sum_times_target_gate() -> None:
    enc = encoder("navigation")
    o = obs(2, fill=0.3)
    from mtnav.thinking.geometry import valid_mask, zero_padding
    from mtnav.thinking.navigation import egocentric_tomg

    mask = valid_mask(o["tomg_count"], 27)
    nodes = zero_padding(egocentric_tomg(o["tomg"], o["pose"]), mask)
    weights = enc.node_weights(nodes, mask)
    assert torch.allclose(weights.sum(-1), torch.ones(2), atol=1e-6)
    assert (weights[~mask] == 0).all()
    gate = enc.target_gate(F.one_hot(o["target"], 22).float())
    expected = (weights[..., None] * enc.node_features(nodes)).sum(1) * gate
    out = enc(o)
    assert out.shape == (2, CFG.navigation_channels, 7, 7)
    assert torch.allclose(out[:, :, 3, 5], expected, atol=1e-6)
    assert torch.equal(out[:, :, 0, 0], out[:, :, 6, 6])  # a tiled vector


def test_empty_memories_give_zero_outputs() -> None:
    o = obs(2, fill=0.0)
    o["history_count"] = torch.zeros(2, dtype=torch.long)
    for name in ("navigation", "exploration", "obstacle"):
        assert torch.count_nonzero(encoder(name)(o)) == 0, name


# ------------------------------------------------------------------------------------ exploration / obstacle
def test_exploration_is_the_mean_of_the_node_mlp_over_valid_nodes() -> None:
    enc = encoder("exploration")
    o = obs(1)
    o["history_count"] = torch.tensor([2])
    feats = polar_history(o["history"][:, :2], o["pose"])
    expected = enc.nodes(feats).mean(1)
    assert torch.allclose(enc(o)[:, :, 0, 0], expected, atol=1e-6)


def test_obstacle_is_the_mean_of_the_node_mlp_over_valid_cells() -> None:
    enc = encoder("obstacle")
    o = obs(1)
    o["obstacle_count"] = torch.tensor([3])
    feats = polar(egocentric_xz(o["obstacles"][:, :3], o["pose"]))
    assert torch.allclose(enc(o)[:, :, 2, 2], enc.nodes(feats).mean(1), atol=1e-6)


@pytest.mark.parametrize(
    ("name", "key", "count_key"),
    [("navigation", "tomg", "tomg_count"), ("exploration", "history", "history_count"),
     ("obstacle", "obstacles", "obstacle_count")],
)
def test_padded_memory_slots_never_change_the_output(name: str, key: str, count_key: str) -> None:
    enc = encoder(name)
    o = obs(2, fill=0.4)
    clean = enc(o)
    garbage = dict(o)
    rows = o[key].clone()
    count = int(o[count_key][0])
    rows[:, count:] = torch.randn_like(rows[:, count:]) * 1e3
    rows[:, -1] = float("nan")
    garbage[key] = rows
    assert torch.equal(enc(garbage), clean)
    longer = dict(o)  # the same memory in a larger buffer
    longer[key] = torch.cat((o[key], torch.full_like(o[key][:, :7], 5.0)), dim=1)
    assert torch.allclose(enc(longer), clean, atol=1e-6)


# ------------------------------------------------------------------------------------------------------- MTC
def test_mtc_recalibrates_each_thinking_by_a_shared_squeeze() -> None:
    mtc = MultipleThinkingCollaboration([1, 2], hidden=2)
    with torch.no_grad():
        mtc.squeeze.weight.copy_(torch.tensor([[1.0, 0.0, 1.0], [0.0, -1.0, 0.0]]))
        mtc.squeeze.bias.copy_(torch.tensor([0.0, 0.5]))
        mtc.excite.weight.copy_(torch.tensor([[1.0, 1.0], [2.0, 0.0], [0.0, 0.0]]))  # W_1 (1 row), W_2 (2 rows)
        mtc.excite.bias.copy_(torch.tensor([0.0, 0.0, 1.0]))
    a = torch.full((1, 1, 7, 7), 2.0)  # mean 2
    b = torch.stack((torch.full((7, 7), 1.0), torch.full((7, 7), 3.0)))[None]  # means 1, 3
    out_a, out_b = mtc([a, b])
    z = torch.relu(torch.tensor([2.0 + 3.0, -1.0 + 0.5]))  # = (5, 0)
    gate_a = torch.sigmoid(z.sum())
    gate_b = torch.sigmoid(torch.tensor([2 * z[0], 1.0]))
    assert torch.allclose(out_a, a * gate_a)
    assert torch.allclose(out_b[0, 0], b[0, 0] * gate_b[0]) and torch.allclose(out_b[0, 1], b[0, 1] * gate_b[1])


def test_mtc_refuses_a_single_thinking() -> None:
    with pytest.raises(ValueError, match="at least two"):
        MultipleThinkingCollaboration([64], hidden=8)
