"""PPO: epochs of minibatches over the rollout, the clipped surrogate against the acting policy's log-probs."""

from __future__ import annotations

import numpy as np
import torch

from mtnav.train.algos.base import Learner, Rollout
from mtnav.train.losses import ppo_loss


def update(rollout: Rollout, learner: Learner) -> dict[str, float]:
    """``ppo_epochs`` passes, each over ``ppo_minibatches`` minibatches of whole environments (their LSTM sequences
    stay intact); the metrics are the means over the minibatch steps."""
    st, cfg = rollout.storage, learner.cfg
    logs: list[dict[str, float]] = []
    per = cfg.num_envs // cfg.ppo_minibatches
    for _ in range(cfg.ppo_epochs):
        order = torch.randperm(cfg.num_envs, device=st.actions.device)
        for k in range(cfg.ppo_minibatches):
            idx = order[k * per:(k + 1) * per]
            logits, values = learner.replay(idx)
            parts = ppo_loss(logits, values, st.actions[:, idx].reshape(-1), st.log_probs[:, idx].reshape(-1),
                             st.advantages[:, idx].reshape(-1), st.returns[:, idx].reshape(-1), cfg.ppo_clip,
                             cfg.entropy_coef, cfg.value_coef)
            logs.append({**parts.floats(), "grad_norm": learner.step(parts)})
    return {k: float(np.mean([d[k] for d in logs])) for k in logs[0]}
