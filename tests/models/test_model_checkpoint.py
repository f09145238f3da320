"""Checkpoints: a round trip restores identical outputs; damaged or foreign files are refused by name."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch

from mtnav.constants import TARGET_CLASSES
from mtnav.models import preset_config
from mtnav.models.policy import build_policy
from mtnav.models.checkpoint import CheckpointError, load_checkpoint, read_checkpoint, save_checkpoint
from mtnav.models.observation import dummy_observation


def perturbed(model):
    """Weights away from their initial values, so a load that silently re-initialised would be caught."""
    torch.manual_seed(1)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return model.eval()


def outputs(model, obs):
    with torch.no_grad():
        logits, value, hidden, extras = model(obs, model.initial_state(2))
    return logits, value, hidden[0], extras["activations"]


def assert_same(a, b) -> None:
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1]) and torch.equal(a[2], b[2])
    assert a[3].keys() == b[3].keys() and all(torch.equal(a[3][k], b[3][k]) for k in a[3])


def test_round_trip_restores_identical_outputs(tmp_path) -> None:
    model = perturbed(build_policy(preset_config("small", ["done_logit_scale=0.58"])))
    obs = dummy_observation(2, seed=4)
    path = save_checkpoint(tmp_path / "ckpt" / "mt.pt", model, extra={"episodes": 1234, "note": "x"})
    loaded, extra = load_checkpoint(path)
    assert loaded.cfg == model.cfg and extra == {"episodes": 1234, "note": "x"}
    assert not loaded.training
    assert_same(outputs(model, obs), outputs(loaded, obs))


def test_round_trip_of_a_zero_shot_model_keeps_its_class_embeddings(tmp_path) -> None:
    path = tmp_path / "emb.h5"
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        for c in TARGET_CLASSES:
            f[c] = rng.normal(size=6).astype(np.float32)
    cfg = preset_config("mt_zs", ["size=small", f"embeddings={path}", "embedding_dim=6"])
    model = perturbed(build_policy(cfg))
    obs = dummy_observation(2, seed=5, embedding_dim=6)
    saved = save_checkpoint(tmp_path / "zs.pt", model)
    path.unlink()  # the checkpoint alone must rebuild the model
    loaded, _ = load_checkpoint(saved)
    assert torch.equal(loaded.encoders["search"].attention.class_embeddings,
                       model.encoders["search"].attention.class_embeddings)
    assert_same(outputs(model, obs), outputs(loaded, obs))


def test_random_baseline_round_trips(tmp_path) -> None:
    loaded, _ = load_checkpoint(save_checkpoint(tmp_path / "r.pt", build_policy(preset_config("random"))))
    assert loaded.cfg.agent == "random"


def test_damaged_and_foreign_files_are_refused_by_name(tmp_path) -> None:
    good = save_checkpoint(tmp_path / "good.pt", build_policy(preset_config("baseline", ["size=small"])))
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(CheckpointError, match="truncated.pt: not a readable mtnav model checkpoint"):
        load_checkpoint(truncated)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00not a checkpoint at all")
    with pytest.raises(CheckpointError, match="garbage.pt"):
        load_checkpoint(garbage)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(CheckpointError, match="foreign.pt: not an mtnav model checkpoint"):
        read_checkpoint(foreign)
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_checkpoint(tmp_path / "missing.pt")


def test_weights_that_do_not_fit_the_config_are_refused(tmp_path) -> None:
    path = save_checkpoint(tmp_path / "m.pt", build_policy(preset_config("small")))
    payload = torch.load(path, weights_only=True)
    payload["config"]["lstm_hidden"] = 64
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="m.pt: weights do not fit"):
        load_checkpoint(path)


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_weights_with_non_finite_values_are_refused(tmp_path, value) -> None:
    """A diverged run's weights evaluate to SR 0 without a word; the loader names the file and a tensor."""
    path = save_checkpoint(tmp_path / "m.pt", build_policy(preset_config("small")))
    payload = torch.load(path, weights_only=True)
    name = sorted(payload["state_dict"])[3]
    payload["state_dict"][name].view(-1)[0] = value
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match=rf"m.pt: weights hold non-finite values .*{name}"):
        load_checkpoint(path)


class _Payload:
    def __reduce__(self):
        import os

        return (os.system, ("true",))


def test_a_file_holding_code_is_refused_without_torchs_advice_to_unsafely_retry(tmp_path) -> None:
    path = tmp_path / "evil.pt"
    torch.save({"format": "mtnav-model", "x": _Payload()}, path)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(path)
    msg = str(e.value)
    assert "evil.pt" in msg and "posix.system" in msg
    assert "weights_only" not in msg and "succeed" not in msg and "\n" not in msg
