"""A2C: one step on the whole rollout, the policy gradient with GAE advantages, the value loss and the entropy."""

from __future__ import annotations

import torch

from mtnav.train.algos.base import Learner, Rollout
from mtnav.train.losses import a2c_loss


def update(rollout: Rollout, learner: Learner) -> dict[str, float]:
    """One A2C update; the loss is taken on the rollout's own forward passes where it kept them."""
    st, cfg = rollout.storage, learner.cfg
    if rollout.graph is not None:
        logits, values = torch.cat(rollout.graph[0]), torch.cat(rollout.graph[1])
        rollout.graph = None  # used once: its autograd graph is freed by the backward
    else:
        logits, values = learner.replay(None)
    parts = a2c_loss(logits, values, st.actions.reshape(-1), st.advantages.reshape(-1), st.returns.reshape(-1),
                     cfg.entropy_coef, cfg.value_coef)
    return {**parts.floats(), "grad_norm": learner.step(parts)}
