"""The train bench's arithmetic bound: its FLOP count against a hand count of the Baseline's matmuls."""

from __future__ import annotations

from mtnav.config.model_presets import preset_config
from mtnav.bench.train import step_flops


def test_flop_count_of_the_small_baseline_matches_the_hand_count():
    cfg = preset_config("baseline", ["size=small"])  # intuition 512 -> 16, fusion 16 -> 8, LSTM 392 -> 128
    conv = 2 * 512 * 16 * 49  # the 1x1 convolution at each of the 49 cells
    fusion = 2 * 16 * 8 * 49  # W_G at each cell
    lstm_x, lstm_h = 2 * 392 * 4 * 128, 2 * 128 * 4 * 128  # input and recurrent projections of the 4 gates
    heads = 2 * 128 * 6 + 2 * 128 * 32 + 2 * 32 * 1  # actor, critic's two layers
    forward = conv + fusion + lstm_x + lstm_h + heads
    # backward: weight and input gradients (2x forward each), except the inputs that need no gradient: the image
    # (under the convolution) and the initial hidden state (under the recurrent projection)
    backward = 2 * forward - conv - lstm_h
    got_forward, got_both = step_flops(cfg, batch=8)
    assert got_forward == forward
    assert got_both == forward + backward
