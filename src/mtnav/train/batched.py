"""The default trainer: synchronous, batched A2C (or PPO) over the vector environment, optionally distributed.

Each update: ``rollout`` steps of ``num_envs`` environments (actions sampled, dropout on, as the family acts while
training), GAE over the rollout, and one Adam step on the family's loss (A2C) or ``ppo_epochs`` epochs of
``ppo_minibatches`` minibatches of whole environments (PPO). A2C keeps the rollout's autograd graph and
back-propagates through it (truncated BPTT over the rollout, as A3C); PPO runs the rollout under ``no_grad`` and
replays it through the policy from its first LSTM state with the episode-start masks. Every forward pass and
backward goes through one seam, :class:`~mtnav.speed.SpeedPath` (compile, bf16, the LSTM and cell tapes; none of
them with ``speed=plain``), so this file is the algorithm alone. Everything is seeded, so on CPU a run is a function
of its config, and a resumed run — which restores RNGs, env state and LSTM state — equals the uninterrupted one.

Distributed (``torchrun``): every rank runs its own environments on its own share of the training scenes and
starts from rank 0's weights; A2C all-reduces the mean of the ranks' gradients after each backward (PPO through
``DistributedDataParallel``), so replicas stay identical; counters are summed over ranks, and rank 0 alone
validates, logs and writes checkpoints.
"""

from __future__ import annotations

import hashlib
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from mtnav.models.policy import build_policy
from mtnav.speed.path import CompileClock, SpeedPath, compile_clock, set_threads, wants_cells
from mtnav.train.bookkeeping import RunBook
from mtnav.train.hooks import Tick, run_hooks, standard_hooks
from mtnav.train.common import TrainingError, pick_device
from mtnav.config.train import TrainConfig
from mtnav.train.envs import (
    RmaWindow, close_rma_window, make_train_env, observation_tensors, open_dataset, rma_window, train_scenes,
)
from mtnav.train.algos import UPDATES, Learner, Rollout
from mtnav.train.losses import LossParts, action_stats
from mtnav.train.reduce import any_rank, average_gradients, broadcast_module, sum_over_ranks
from mtnav.train.state import env_state, rng_state, set_env_state, set_rng_state
from mtnav.train.storage import RolloutStorage
from mtnav.thinking.cells import CELLS

log = logging.getLogger(__name__)


class BatchedTrainer:
    """``BatchedTrainer(cfg, run_dir).train()``; ``run_dir`` None trains without writing anything (tests, bench)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None = None, resume: bool = False) -> None:
        """The run's parts in the order they depend on each other: ranks and seeds, the policy and its envs, the
        update (speed seam, optimiser, storage), the counters and hooks, the first episodes (or the checkpoint's)."""
        self.cfg = cfg
        self.run_dir = run_dir
        self._join_ranks_and_seed()
        self._build_policy_and_envs()
        self._build_update()
        self.steps = 0  # counters, global over ranks
        self.episodes = 0  # training episodes ended
        self.started = 0  # training episodes started (the R_MA clock)
        self.updates = 0
        self.book = RunBook(cfg, run_dir, main=self.is_main)
        self.hooks = standard_hooks(cfg, self.governor)  # run after each update, in order (mtnav.train.hooks)
        self._start_episodes()
        if resume:
            self._resume()
        self.book.open(self.dataset, self.steps, resume)

    def _join_ranks_and_seed(self) -> None:
        cfg = self.cfg
        self.distributed = dist.is_available() and dist.is_initialized()
        self.rank = dist.get_rank() if self.distributed else 0
        self.world = dist.get_world_size() if self.distributed else 1
        self.is_main = self.rank == 0
        self.device = pick_device(cfg.device)
        self.governor = set_threads(cfg.threads, self.world)  # None: the option fixed them
        torch.manual_seed(cfg.seed + self.rank)
        np.random.seed(cfg.seed + self.rank)

    def _build_policy_and_envs(self) -> None:
        cfg = self.cfg
        self.model_cfg = cfg.model_config()
        self.rma = rma_window(cfg, self.model_cfg)  # when R_MA is paid (a window left to the run closes later)
        self.dataset = open_dataset(cfg.data)
        self.scenes = train_scenes(self.dataset, self.rank, self.world)
        self.policy = build_policy(self.model_cfg).to(self.device)
        self.policy.train()
        # on a GPU each observation is copied to the device at once, so env workers may hand out their buffers
        self.env = make_train_env(self.dataset, cfg, self.model_cfg, cfg.num_envs, self.scenes,
                                  copy_obs=self.device.type == "cpu",
                                  cells=wants_cells(self.policy, cfg.image_cells, cfg.speed == "plain"))
        self.cells = bool(getattr(self.env, "cells", False))

    def _build_update(self) -> None:
        """The speed seam, the network the update differentiates (DDP for distributed PPO), Adam, the storage."""
        cfg = self.cfg
        # A2C keeps its rollout's graph, distributed or not (each rank all-reduces its gradients by hand after the
        # backward, see _step); PPO replays its rollout through DistributedDataParallel.
        self.keep_graph = cfg.trainer == "a2c"
        self.speed = SpeedPath(self.policy, self.device, keep_graph=self.keep_graph, plain=cfg.speed == "plain",
                               precision=cfg.precision, compile_mode=cfg.compile, total_steps=cfg.total_steps,
                               dropout=self.model_cfg.dropout > 0,
                               image_table=self.env.image_table if self.cells else None)
        self.bf16 = self.speed.bf16
        self.net: nn.Module = self.policy
        if self.distributed and not self.keep_graph:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.net = nn.parallel.DistributedDataParallel(self.policy, device_ids=ids)
        elif self.distributed:  # every rank starts from rank 0's weights, as DDP would broadcast them
            broadcast_module(self.policy)
        # fused: one pass over each parameter instead of six (the paper-size model's 10M parameters: about 16 ms a
        # step against 88 on one core); the same update to float rounding (tests/train/test_train_batched.py)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=cfg.lr, eps=cfg.adam_eps, amsgrad=cfg.amsgrad,
                                          fused=self.device.type in ("cpu", "cuda"))
        self.keys = self.speed.keys
        space = self.env.single_observation_space
        shapes = {} if self.keep_graph else {  # a kept graph needs no replay, so no stored observations
            k: (tuple(space[k].shape), _torch_dtype(space[k].dtype)) for k in self.keys}
        self.storage = RolloutStorage(cfg.rollout, cfg.num_envs, shapes, self.device)
        self.rollout = Rollout(self.storage)  # the last one collected
        self.learner = Learner(self._replay, self._learn, cfg)

    def _start_episodes(self) -> None:
        self.obs, _ = self.env.reset(seed=self.cfg.seed + self.rank)
        self.started = self._sum(self.env.training_episodes)
        self.env.training_episodes = self.started
        self.hidden = self.policy.initial_state(self.cfg.num_envs, self.device)
        self.mask = torch.zeros(self.cfg.num_envs, device=self.device)  # the first step starts episodes

    # --------------------------------------------------------------------------------------------- helpers
    def _sum(self, value: float) -> int:
        return sum_over_ranks(value, self.device)

    def finished(self) -> bool:
        done = self.book.finished(self.steps, self.episodes)
        if self.distributed and self.cfg.plateau_window:  # rank 0 alone validates: every rank takes its verdict
            done = any_rank(done, self.device)
        return done

    # --------------------------------------------------------------------------------------------- rollout
    def collect(self) -> tuple[int, int]:
        """One rollout into the storage; returns the episodes that ended and that started on this rank.

        A2C in one process keeps the rollout's graph (as A3C does: the loss is taken on the very forward passes
        that chose the actions, dropout masks included) instead of replaying it; PPO and distributed A2C replay.
        """
        st, env = self.storage, self.env
        st.start(self.hidden)
        self.hidden = st.hidden0
        clock = env.training_episodes = self.started
        self.rollout = Rollout(st, ([], []) if self.keep_graph else None)
        ended = 0
        with self.speed.rollout():
            for _ in range(self.cfg.rollout):
                obs = observation_tensors(self.obs, self.device, self.keys)
                logits, value, self.hidden = self.speed.step(obs, self.hidden, self.mask)
                logits_d = logits.detach()
                action = torch.multinomial(torch.softmax(logits_d, -1), 1).squeeze(-1)
                log_prob, _ = action_stats(logits_d, action)
                self.obs, reward, terminated, truncated, info = env.step(action.cpu().numpy())
                done = torch.as_tensor(terminated | truncated, dtype=torch.float32, device=self.device)
                st.insert(obs, self.mask, action, log_prob, value.detach(),
                          torch.as_tensor(reward, dtype=torch.float32, device=self.device), done)
                if self.rollout.graph is not None:
                    self.rollout.graph[0].append(logits)
                    self.rollout.graph[1].append(value)
                self.mask = 1.0 - done
                ended += self.book.stats.add_info(info)
            self.hidden = (self.hidden[0].detach(), self.hidden[1].detach())
            last_value = self.speed.value(observation_tensors(self.obs, self.device, self.keys),
                                          self.hidden, self.mask)
        st.compute_returns(last_value, self.cfg.gamma, self.cfg.gae_lambda)
        return ended, env.training_episodes - clock

    # --------------------------------------------------------------------------------------------- update
    def _step(self, parts: LossParts) -> float:
        """One optimizer step on ``parts.total``: backward, the ranks' mean gradient, clipping; the norm."""
        self.optimizer.zero_grad(set_to_none=True)
        self.speed.backward(parts.total)
        if self.distributed and self.net is self.policy:
            average_gradients(list(self.policy.parameters()), self.world)
        norm = nn.utils.clip_grad_norm_(self.policy.parameters(), self.cfg.max_grad_norm)
        if not torch.isfinite(norm):
            raise TrainingError(self._nan_message(f"gradient norm {float(norm)}"))
        self.optimizer.step()
        return float(norm)

    def _nan_message(self, what: str) -> str:
        last = self.book.last_ckpt
        kept = f"the last checkpoint is {last}" if last else "no checkpoint was written yet"
        return (f"non-finite {what} at update {self.updates} (step {self.steps}): stopping without writing a "
                f"checkpoint; {kept}. Try a lower lr or max_grad_norm.")

    def _check_finite(self, loss: torch.Tensor) -> None:
        """All ranks agree whether the loss is finite, so one NaN stops them all instead of hanging the rest."""
        if any_rank(not bool(torch.isfinite(loss)), self.device):
            raise TrainingError(self._nan_message(f"loss ({float(loss.detach())} on rank {self.rank})"))

    def update(self, rollout: Rollout | None = None) -> dict[str, float]:
        """One update on ``rollout`` (default: the one just collected): A2C's one step, or PPO's epochs of
        minibatches (:mod:`mtnav.train.algos`)."""
        self.policy.train()
        return UPDATES[self.cfg.trainer](rollout or self.rollout, self.learner)

    def _replay(self, idx: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        st = self.storage
        if idx is None:
            return self.speed.replay(self.net, st.flat_obs(), st.hidden_of(), st.masks.reshape(-1))
        return self.speed.replay(self.net, st.flat_obs(idx), st.hidden_of(idx), st.masks[:, idx].reshape(-1))

    def _learn(self, parts: LossParts) -> float:
        self._check_finite(parts.total)
        return self._step(parts)

    # --------------------------------------------------------------------------------------------- loop
    def train(self) -> dict[str, Any]:
        """Run until ``total_steps`` / ``total_episodes``; returns the final counters and validation."""
        cfg = self.cfg
        per_update = cfg.rollout * cfg.num_envs * self.world
        clock = compile_clock()
        t0, steps0, compiled0 = time.perf_counter(), self.steps, clock.seconds
        final_val = None
        try:
            while not self.finished():
                mark = (clock.count, clock.seconds)
                ended, started = self.collect()
                self.started += self._sum(started)
                self.episodes += self._sum(ended)
                losses = self.update()
                self.updates += 1
                self._note_compile(clock, *mark)
                before, self.steps = self.steps, self.steps + per_update
                fps = (self.steps - steps0) / max(time.perf_counter() - t0, 1e-9)
                run_hooks(self, Tick(before, self.steps, losses, fps))  # governor, R_MA, log, validation, ckpt
            final_val = self.validate()
            self.checkpoint()
            if self.distributed:
                dist.barrier()  # the other ranks wait for rank 0's validation and checkpoint
        except BaseException:
            self.book.close(failed=True)  # the error that stopped the run is the one reported
            raise
        finally:
            self.book.close()
            self.env.close()  # env worker processes, if any
        return self.book.finish({"steps": self.steps, "episodes": self.episodes, "updates": self.updates,
                                 "seconds": time.perf_counter() - t0, "val": final_val, "compiled": self.speed.compiled,
                                 "compile_s": round(clock.seconds - compiled0, 1),
                                 "param_digest": self.param_digest()})

    def _note_compile(self, clock: CompileClock, count: int, seconds: float) -> None:
        """Say what an update spent compiling (the first one; again after a new thread count): on a fresh machine it
        is minutes of the first update, not the trainer's speed."""
        if clock.count != count and self.is_main:
            log.info("torch.compile: %.1f s compiling the policy step in update %d (%d torch thread(s); Inductor's "
                     "cache makes the next run's compile shorter)", clock.seconds - seconds, self.updates,
                     torch.get_num_threads())

    def param_digest(self) -> str:
        """A hash of the weights' bytes: replicas of a distributed run must agree on it."""
        h = hashlib.sha1()
        for p in self.policy.parameters():
            h.update(p.detach().cpu().contiguous().numpy().tobytes())
        return h.hexdigest()

    def log(self, tick: Tick) -> None:
        if self.is_main:
            rma = float(self.rma.active(self.started))
            self.book.log(self.steps, self.episodes, tick.fps, tick.losses, {"rma_active": rma})

    def close_rma(self, window: RmaWindow) -> None:
        """A window left to the run's length closes: the episodes started so far were its last to earn R_MA."""
        self.rma = window
        close_rma_window(self.env, window)

    def validate(self) -> dict[str, Any] | None:
        return self.book.validate(self.steps, self.policy, self._extra)

    def checkpoint(self) -> None:
        self.book.checkpoint(self.steps, self.policy, self._extra)

    # --------------------------------------------------------------------------------------------- state
    def _extra(self) -> dict[str, Any]:
        counters = {"steps": self.steps, "episodes": self.episodes, "started": self.started, "updates": self.updates,
                    "rma_window": None if self.rma.open else self.rma.episodes}
        return self.book.extra(
            self.optimizer, counters, rng=rng_state(), env=env_state(self.env),
            hidden=[self.hidden[0].cpu(), self.hidden[1].cpu()], mask=self.mask.cpu(),
            # what the next step reads, in its memory layout (a channels-last map convolves by another kernel path)
            obs={k: torch.from_numpy(np.asarray(self.obs[k]).copy(order="K")) for k in self.keys})

    def _image_form(self, obs: dict[str, np.ndarray]) -> None:
        """A checkpoint's last observation with its maps in this run's form (dense or cells; written before the
        option existed, or resumed with another ``image_cells``): the env gives the same maps in the other form."""
        have, want = ("image", CELLS) if self.cells else (CELLS, "image")
        if have in obs and want in self.keys:
            obs.pop(have)
            obs[want] = self.env.current_image(cells=self.cells)

    def _resume(self) -> None:
        def restore(payload: dict[str, Any]) -> None:
            self.policy.load_state_dict(payload["state_dict"])
            self.optimizer.load_state_dict(payload["extra"]["optimizer"])

        extra = self.book.resume(restore)
        if extra is None:
            return  # killed before its first checkpoint: start from scratch
        c = extra["counters"]
        self.steps, self.episodes, self.started, self.updates = c["steps"], c["episodes"], c["started"], c["updates"]
        if self.rma.open and c.get("rma_window") is not None:
            self.close_rma(RmaWindow(int(c["rma_window"])))
        if self.rank == 0:  # other ranks continue with fresh episodes from their own seeds
            set_env_state(self.env, extra["env"])
            self.obs = {k: v.numpy().copy(order="K") for k, v in extra["obs"].items()}
            self._image_form(self.obs)
            set_rng_state(extra["rng"])
            self.hidden = (extra["hidden"][0].to(self.device), extra["hidden"][1].to(self.device))
            self.mask = extra["mask"].to(self.device)
        else:
            torch.manual_seed(self.cfg.seed + self.rank + self.steps)
        self.env.training_episodes = self.started


def _torch_dtype(dtype: Any) -> torch.dtype:
    return torch.from_numpy(np.zeros(0, dtype=dtype)).dtype
