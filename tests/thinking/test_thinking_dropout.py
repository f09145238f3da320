"""FastDropout: nn.Dropout's distribution and expectation from cheaper random bits (checked by counting)."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from mtnav.thinking.dropout import FastDropout


def test_drop_rate_and_scale_match_the_configured_rate() -> None:
    torch.manual_seed(0)
    drop = FastDropout(0.3).train()
    x = torch.full((1000, 1000), 2.0)
    out = drop(x)
    dropped = (out == 0).float().mean().item()
    # binomial standard error of a rate of 0.3 over 10^6 units: 4.6e-4; allow 5 of them
    assert abs(dropped - 0.3) < 5 * math.sqrt(0.3 * 0.7 / 1e6)
    kept = out[out != 0]
    assert torch.allclose(kept, torch.full_like(kept, 2.0 * 65536 / (65536 - round(0.3 * 65536))))
    assert abs(out.mean().item() - 2.0) < 0.01  # the expectation is kept, as nn.Dropout keeps it
    assert abs(drop.scale - 1 / 0.7) < 1e-4


def test_eval_and_zero_rate_are_the_identity() -> None:
    x = torch.randn(4, 5)
    assert FastDropout(0.5).eval()(x) is x
    assert FastDropout(0.0).train()(x) is x
    with pytest.raises(ValueError, match="dropout rate"):
        FastDropout(1.0)


def test_the_seed_fixes_the_mask_and_the_gradient_is_the_mask() -> None:
    drop = FastDropout(0.5).train()
    x = torch.randn(8, 16, 7, 7, requires_grad=True)
    torch.manual_seed(3)
    a = drop(x)
    torch.manual_seed(3)
    b = drop(x)
    assert torch.equal(a, b)
    (grad,) = torch.autograd.grad(a.sum(), x)
    assert torch.equal(grad, torch.where(a != 0, 2.0, 0.0))  # kept units pass the gradient times 1/(1 - p)


def test_memory_order_and_dtype_are_kept() -> None:
    torch.manual_seed(1)
    drop = FastDropout(0.25).train()
    x = torch.rand(4, 16, 7, 7).add_(1).contiguous(memory_format=torch.channels_last).bfloat16()
    out = drop(x)
    assert out.dtype == torch.bfloat16 and out.is_contiguous(memory_format=torch.channels_last)
    zero = out == 0
    assert torch.equal(out[~zero], x[~zero] * torch.tensor(4 / 3).bfloat16())  # the scale in x's dtype, as F.dropout
    # a strided view (not dense) falls back to F.dropout and still drops about a quarter
    view = torch.ones(200, 400)[:, ::2]
    assert abs((drop(view) == 0).float().mean().item() - 0.25) < 0.02


def test_same_distribution_as_nn_dropout_per_unit() -> None:
    """Each unit is dropped independently: the rate is flat over positions, as F.dropout's."""
    torch.manual_seed(2)
    drop = FastDropout(0.5).train()
    counts = sum((drop(torch.ones(64, 49)) == 0).float() for _ in range(400))
    reference = sum((F.dropout(torch.ones(64, 49), 0.5, True) == 0).float() for _ in range(400))
    # per-unit drop counts ~ Binomial(400, 0.5): mean 200, sd 10; both spread alike
    assert abs(counts.mean().item() - 200) < 2 and abs(reference.mean().item() - 200) < 2
    assert 6 < counts.std().item() < 14 and 6 < reference.std().item() < 14
