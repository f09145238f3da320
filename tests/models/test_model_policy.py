"""The assembled policy: shapes for every preset, gradients into every thinking, recurrence and resets."""

from __future__ import annotations

import pytest
import torch

from mtnav.constants import DONE
from mtnav.models import preset_config, preset_names
from mtnav.models.policy import ThinkingPolicy, build_policy
from mtnav.models.baselines import RandomPolicy
from mtnav.config.model import ConfigError
from mtnav.models.observation import dummy_observation
from mtnav.models.summary import model_parts

ZS_SMALL = ["size=small"]


def small_model(preset: str = "small", extra: list[str] | None = None, seed: int = 0):
    torch.manual_seed(seed)
    overrides = ["size=small", *(extra or [])]
    cfg = preset_config(preset, overrides)
    embeddings = torch.randn(22, cfg.embedding_dim) if cfg.zero_shot else None
    return build_policy(cfg, class_embeddings=embeddings)


def observation(model, batch: int, seed: int = 3) -> dict[str, torch.Tensor]:
    return dummy_observation(batch, seed=seed, embedding_dim=model.cfg.embedding_dim if model.cfg.zero_shot else None)


@pytest.mark.parametrize("preset", [p for p in preset_names()])
def test_every_preset_gives_logits_values_and_activations(preset: str) -> None:
    model = small_model(preset).eval()
    o = observation(model, 3)
    logits, value, hidden, extras = model(o, model.initial_state(3), torch.ones(3))
    assert logits.shape == (3, 6) and value.shape == (3,)
    assert torch.isfinite(logits).all() and torch.isfinite(value).all()
    assert set(extras["activations"]) == set(model.cfg.thinkings)
    for name, out in extras["thinking_outputs"].items():
        assert torch.allclose(extras["activations"][name], out.mean((1, 2, 3)))
    if isinstance(model, ThinkingPolicy):
        assert hidden[0].shape == (model.cfg.lstm_layers, 3, model.cfg.lstm_hidden)


@pytest.mark.parametrize("drop", ["search", "navigation", "exploration", "obstacle"])
def test_any_subset_of_thinkings_builds(drop: str) -> None:
    names = ",".join(n for n in ("intuition", "search", "navigation", "exploration", "obstacle") if n != drop)
    model = small_model("mt", [f"thinkings={names}", "mtc=false"]).eval()
    logits, *_ = model(observation(model, 2), model.initial_state(2))
    assert drop not in model.encoders and logits.shape == (2, 6)


def test_paper_sizes() -> None:
    model = build_policy(preset_config("paper"))
    parts = model_parts(model)
    assert model.lstm.cells[0].input_size == 3136 and model.lstm.layers == 2 and model.lstm.hidden_size == 512
    assert parts["thinking/intuition"] == 512 * 64 + 64
    assert parts["lstm"] == 4 * 512 * (3136 + 512) + 2 * 4 * 512 + 4 * 512 * (512 + 512) + 2 * 4 * 512
    assert parts["actor"] == 512 * 6 + 6 and parts["critic"] == 512 * 64 + 64 + 64 + 1
    extras = model.eval()(dummy_observation(1), model.initial_state(1))[3]
    channels = {n: t.shape[1] for n, t in extras["thinking_outputs"].items()}
    assert channels == {"intuition": 64, "search": 22, "navigation": 32, "exploration": 32, "obstacle": 32}


@pytest.mark.parametrize("preset", ["small", "mt_zs"])
def test_every_thinking_receives_a_gradient(preset: str) -> None:
    model = small_model(preset).train()
    o = observation(model, 4)
    warm = tuple(torch.randn_like(x) for x in model.initial_state(4))  # W_hh has no gradient from a zero state
    logits, value, _, _ = model(o, warm)
    (torch.log_softmax(logits, -1)[:, 0].sum() + value.sum()).backward()
    for name, encoder in model.encoders.items():
        grads = [p.grad for p in encoder.parameters()]
        assert all(g is not None for g in grads), name
        assert sum(float(g.abs().sum()) for g in grads) > 0, name
    for part in (model.collaboration, model.fusion, model.lstm, model.actor, model.critic):
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in part.parameters())


def test_sequence_forward_equals_stepping_with_resets() -> None:
    model = small_model().eval()
    t, b = 3, 2
    o = observation(model, t * b)
    masks = torch.tensor([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    state = model.initial_state(b)
    state = (torch.randn_like(state[0]), torch.randn_like(state[1]))
    logits, value, (h, c), _ = model(o, state, masks)
    step_state = state
    for i in range(t):
        rows = slice(i * b, (i + 1) * b)
        step_logits, step_value, step_state, _ = model({k: v[rows] for k, v in o.items()}, step_state, masks[i])
        assert torch.allclose(step_logits, logits[rows], atol=1e-6)
        assert torch.allclose(step_value, value[rows], atol=1e-6)
    assert torch.allclose(step_state[0], h) and torch.allclose(step_state[1], c)


def test_a_zero_mask_resets_the_state() -> None:
    model = small_model().eval()
    o = observation(model, 2)
    warm = tuple(torch.randn_like(x) for x in model.initial_state(2))
    reset = model(o, warm, torch.zeros(2))[0]
    fresh = model(o, model.initial_state(2), torch.ones(2))[0]
    assert torch.allclose(reset, fresh) and not torch.allclose(model(o, warm, torch.ones(2))[0], fresh)


def test_mtc_off_passes_thinking_outputs_unchanged() -> None:
    model = small_model("no_mtc").eval()
    o = observation(model, 2)
    outputs = model(o, model.initial_state(2))[3]["thinking_outputs"]
    assert model.collaboration is None
    assert torch.equal(outputs["intuition"], model.encoders["intuition"](o))


def _gated_and_plain(gate: list[str]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Logits of a small MT model with the Done gate ``gate`` and of the same weights without it, for three
    observations whose target is detected with confidence 0, 0.5 and 1."""
    gated = small_model(extra=gate).eval()
    plain = small_model(extra=["done_logit_scale=0"]).eval()
    plain.load_state_dict(gated.state_dict())
    with torch.no_grad():  # Done logits of both signs, so that the gate's effect on each shows
        plain.actor.bias[DONE] = gated.actor.bias[DONE] = 1.5
    o = observation(plain, 3)
    o["objects"][:, :, 260] = 0.0
    conf = torch.tensor([0.0, 0.5, 1.0])
    o["objects"][torch.arange(3), o["target"], 260] = conf
    return gated(o, gated.initial_state(3))[0], plain(o, plain.initial_state(3))[0], conf


def test_the_release_done_gate_is_the_default() -> None:
    assert small_model().cfg.done_gate == "release" and small_model().cfg.done_logit_scale == 0.58
    a, b, conf = _gated_and_plain([])
    assert torch.allclose(a[:, :DONE], b[:, :DONE])
    # izilu/MT models/baseline.py: actor_out * (0.58 * c on Done, 1 elsewhere): exactly 0 when undetected
    assert a[0, DONE] == 0.0 and b[0, DONE] != 0.0
    assert torch.allclose(a[:, DONE], b[:, DONE] * 0.58 * conf)


def test_the_boost_gate_and_off() -> None:
    a, b, conf = _gated_and_plain(["done_gate=boost"])
    assert torch.allclose(a[:, :DONE], b[:, :DONE])
    assert torch.allclose(a[:, DONE], b[:, DONE] * (1 + 0.58 * conf))  # unchanged where undetected
    off, plain, _ = _gated_and_plain(["done_gate=off"])
    assert torch.equal(off, plain)
    with pytest.raises(ConfigError, match="'done_gate' is 'sometimes'; choose one of release, boost, off"):
        small_model(extra=["done_gate=sometimes"])


def _baseline_outputs(extra: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
    """The Baseline's logits for one observation asked for two different targets, all else equal."""
    model = small_model("baseline", extra=extra).eval()
    with torch.no_grad():  # a Done logit far from 0, so that the scaling shows
        model.actor.bias[DONE] = 2.0
    o = observation(model, 1)
    o["objects"][:, :, 260] = 0.0
    o["objects"][0, 4, 260] = 0.9  # only a Chair is detected
    out = []
    for target in (4, 9):  # Chair, then GarbageCan
        o["target"] = torch.tensor([target])
        o["objects"][:, :, 261] = 0.0
        o["objects"][0, target, 261] = 1.0
        out.append(model(o, model.initial_state(1))[0])
    return out[0], out[1]


def test_the_baseline_reads_its_target() -> None:
    chair, can = _baseline_outputs([])  # the default: the release's Done scaling
    assert chair[0, DONE] > can[0, DONE] + 1.0  # 2 x 1.522 vs 2 x 1
    assert torch.allclose(chair[:, :DONE], can[:, :DONE])
    chair, can = _baseline_outputs(["intuition_target=true", "done_logit_scale=0"])  # the family's tiled target
    assert not torch.allclose(chair[:, :DONE], can[:, :DONE])
    chair, can = _baseline_outputs(["done_logit_scale=0"])  # the earlier Baseline: blind to its target
    assert torch.equal(chair, can)


def test_intuition_target_is_the_convolution_of_the_concatenated_map() -> None:
    model = small_model("baseline", extra=["intuition_target=true"]).eval()
    enc = model.encoders["intuition"]
    o = observation(model, 2)
    code = torch.nn.functional.one_hot(o["target"].long(), 22).float()
    stacked = torch.cat((o["image"], code[:, :, None, None].expand(-1, -1, 7, 7)), dim=1)  # (B, 534, 7, 7)
    weight = torch.cat((enc.conv.weight, enc.target.weight), dim=1)
    expected = torch.relu(torch.nn.functional.conv2d(stacked, weight[:, :, None, None], enc.conv.bias))
    assert torch.allclose(enc(o), expected, atol=1e-5)
    assert "target" in model.required_inputs


def test_a_missing_observation_key_is_named() -> None:
    model = small_model()
    o = observation(model, 1)
    del o["tomg"]
    with pytest.raises(KeyError, match="'tomg' \\(read by navigation\\)"):
        model(o, model.initial_state(1))


def test_random_policy_is_uniform() -> None:
    model = build_policy(preset_config("random"))
    assert isinstance(model, RandomPolicy) and sum(p.numel() for p in model.parameters()) == 0
    logits, value, _, extras = model(dummy_observation(4), model.initial_state(4))
    assert torch.equal(torch.softmax(logits, -1), torch.full((4, 6), 1 / 6)) and torch.equal(value, torch.zeros(4))
    actions = RandomPolicy.act(600, torch.Generator().manual_seed(0))
    assert set(actions.tolist()) == set(range(6))


def test_input_tape_keeps_outputs_and_batches_the_same_gradient() -> None:
    """A trainer's InputTape must not change what the policy computes, only how the backward is batched."""
    from mtnav.speed.lstm_tape import InputTape

    model = small_model().eval()
    t, b = 4, 3
    o = observation(model, t * b)
    masks = torch.tensor([[1.0, 1.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 0.0]])

    def run(tape: InputTape | None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        model.zero_grad(set_to_none=True)
        model.lstm.tape = tape
        state, outs = model.initial_state(b), []
        for i in range(t):
            rows = slice(i * b, (i + 1) * b)
            logits, value, state, _ = model({k: v[rows] for k, v in o.items()}, state, masks[i])
            outs.append(torch.cat([logits, value[:, None]], -1))
        model.lstm.tape = None
        out = torch.cat(outs)
        (out.pow(2).sum() + state[1].sum()).backward()
        if tape is not None:
            assert len(tape.leaves) == t
            tape.backward()
            assert not tape.leaves  # a tape serves one rollout
        return out.detach(), {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}

    plain_out, plain_grads = run(None)
    taped_out, taped_grads = run(InputTape(model.lstm.cells[0]))
    assert torch.equal(plain_out, taped_out)
    assert plain_grads.keys() == taped_grads.keys()
    assert any(n.startswith("encoders.") for n in taped_grads)  # the gradient reached the thinkings
    scale = max(float(g.abs().max()) for g in plain_grads.values())  # equal up to summation order
    for name, grad in plain_grads.items():
        assert torch.allclose(grad, taped_grads[name], rtol=1e-4, atol=1e-6 * scale), name


def test_critic_relu_and_tamsa_norm_options() -> None:
    relu = small_model().eval()
    linear = small_model(extra=["critic_relu=false"]).eval()
    linear.load_state_dict(relu.state_dict())  # same parameters: the ReLU has none
    o = observation(relu, 4)
    h = relu.lstm(relu.fuse(relu.think(o)).view(1, 4, -1), relu.initial_state(4), torch.ones(1, 4))[0][0]
    first = relu.critic[0](h)
    assert torch.allclose(linear(o, linear.initial_state(4))[1], relu.critic[2](first).squeeze(-1), atol=1e-6)
    assert torch.allclose(relu(o, relu.initial_state(4))[1], relu.critic[2](torch.relu(first)).squeeze(-1),
                          atol=1e-6)
    raw = small_model(extra=["tamsa_norm=none"]).eval().encoders["navigation"]
    soft = small_model().eval().encoders["navigation"]
    raw.load_state_dict(soft.state_dict())
    nodes = torch.randn(2, 27, 11)
    mask = torch.arange(27)[None, :] < torch.tensor([[5], [27]])
    scores = soft.node_weights(nodes, mask).log()  # softmax weights: scores up to a per-row constant
    w = raw.node_weights(nodes, mask)
    assert (w[~mask] == 0).all() and not torch.allclose(w.sum(-1), torch.ones(2))
    assert torch.allclose((w - scores)[mask].view(-1)[:5] - (w - scores)[0, 0], torch.zeros(5), atol=1e-5)


@pytest.mark.parametrize("bf16", [False, True])
def test_a_taped_step_without_gradients_computes_what_an_untaped_one_does(bf16: bool) -> None:
    """The rollout's last (bootstrap) step runs under no_grad with the tape still attached, in the rollout's
    autocast region: it reuses the tape's weight copies and must give the untaped step's outputs, recording
    nothing."""
    from mtnav.speed.lstm_tape import InputTape

    model = small_model(extra=["lstm_layers=2"]).eval()
    o = observation(model, 3)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        with torch.no_grad():
            plain = model(o, model.initial_state(3))[0]
        tape = InputTape(model.lstm.cells[0])
        model.lstm.tape = tape
        model(o, model.initial_state(3))  # a grad-enabled step: the tape makes its weight copies
        recorded = (len(tape.leaves), {w: len(p) for w, (_, p) in tape.deferred.items()})
        with torch.no_grad():
            taped = model(o, model.initial_state(3))[0]
        model.lstm.tape = None
    assert len(tape._low) >= 2  # the copies exist, so the no-grad step took the reuse path
    assert (len(tape.leaves), {w: len(p) for w, (_, p) in tape.deferred.items()}) == recorded
    assert torch.equal(plain, taped)
