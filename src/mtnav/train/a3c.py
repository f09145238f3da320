"""The paper's trainer: A3C with Hogwild worker processes sharing one model and one Adam optimizer.

As the family does it (peers.md §3): the model's parameters and the Adam moments live in shared memory; each worker
copies the shared weights into its own model, runs one environment for up to ``a3c_rollout`` steps (fewer when the
episode ends; the LSTM state carries over within an episode, detached), computes the family's loss summed over
the rollout with GAE, clips its gradient norm, writes its gradients into the shared parameters and steps the
shared optimizer — without locks. Workers start with ``spawn``, one torch thread each.

The parent process does no rollouts: it watches the shared step and episode counters, logs the episodes the
workers report, validates and writes checkpoints. A worker that raises reports its traceback through a queue; one
that dies without a word (killed, segfault) is seen by its exit code; either way the parent stops the others and
raises :class:`~mtnav.train.common.TrainingError` naming the worker, instead of waiting forever. The R_MA
schedule's clock is the shared episode counter, so C counts episodes over all workers.
"""

from __future__ import annotations

import os
import queue
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.multiprocessing as mp
from torch import nn

from mtnav.env.scenes import SceneProvider
from mtnav.env.task import ObjectNavEnv
from mtnav.models.policy import build_policy
from mtnav.train.bookkeeping import RunBook
from mtnav.train.hooks import Tick, run_hooks, standard_hooks
from mtnav.train.common import TrainingError
from mtnav.config.train import TrainConfig
from mtnav.models.zeroshot import zero_shot_view
from mtnav.train.envs import (
    SeenGoalsProvider, class_embeddings, close_rma_window, observation_tensors, open_dataset, rma_window, train_task,
)
from mtnav.train.losses import a2c_loss
from mtnav.processes import die_with_parent
from mtnav.train.storage import gae

POLL_S = 0.2


def shared_adam_state(model: nn.Module, amsgrad: bool) -> list[dict[str, torch.Tensor]]:
    """Adam's per-parameter state, allocated once in shared memory so every worker's optimizer uses it."""
    out = []
    for p in model.parameters():
        st = {"step": torch.zeros(()), "exp_avg": torch.zeros_like(p), "exp_avg_sq": torch.zeros_like(p)}
        if amsgrad:
            st["max_exp_avg_sq"] = torch.zeros_like(p)
        for t in st.values():
            t.share_memory_()
        out.append(st)
    return out


def shared_optimizer(model: nn.Module, state: list[dict[str, torch.Tensor]], cfg: TrainConfig) -> torch.optim.Adam:
    """An Adam over the shared parameters whose moments are the shared tensors (not private copies)."""
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, eps=cfg.adam_eps, amsgrad=cfg.amsgrad)
    for p, st in zip(model.parameters(), state):
        opt.state[p] = st
    return opt


def _worker(rank: int, cfg: TrainConfig, shared: nn.Module, adam_state: list, counters: Any, lock: Any,
            stop: Any, reports: Any, owner: int | None = None) -> None:
    if owner is not None:  # nobody would ever set ``stop`` after a kill -9 of the trainer: go with it
        die_with_parent(owner)
    try:
        _work(rank, cfg, shared, adam_state, counters, lock, stop, reports)
    except BaseException:  # noqa: BLE001 — any failure must reach the parent, which stops the run
        reports.put(("error", rank, traceback.format_exc()))
        raise SystemExit(1)


def _work(rank: int, cfg: TrainConfig, shared: nn.Module, adam_state: list, counters: Any, lock: Any, stop: Any,
          reports: Any) -> None:
    torch.set_num_threads(cfg.threads or 1)
    seed = cfg.seed * 1000 + rank + int(counters[0])
    torch.manual_seed(seed)
    model_cfg = cfg.model_config()
    dataset = open_dataset(cfg.data)
    scenes = dataset.split_scenes("train")
    share = scenes[rank % len(scenes)::cfg.workers] if len(scenes) >= cfg.workers else scenes
    provider = SeenGoalsProvider(dataset, model_cfg.zs_split) if model_cfg.zero_shot else SceneProvider(dataset)
    table = class_embeddings(model_cfg)
    env = ObjectNavEnv(provider, config=train_task(cfg, model_cfg), train_scenes=share, embeddings=table,
                       sensors=model_cfg.sensors())
    env.set_zero_shot(zero_shot_view(model_cfg, "train", embeddings=table))  # the unseen classes never detected
    local = build_policy(model_cfg)
    local.train()
    keys = list(local.required_inputs)
    optimizer = shared_optimizer(shared, adam_state, cfg)
    device = torch.device("cpu")

    window = rma_window(cfg, model_cfg)

    def new_episode(first: bool) -> dict[str, np.ndarray]:
        nonlocal window
        with lock:
            k = int(counters[1])
            counters[1] += 1
            if window.closes_at(int(counters[0])) and counters[3] < 0:
                counters[3] = k  # the first worker past the window's steps closes it for all
        if window.open and counters[3] >= 0:
            window = window.closed(int(counters[3]))
            close_rma_window(env, window)
        obs, _ = env.reset(seed=seed if first else None, options={"training_episode": k})
        return obs

    obs = new_episode(True)
    hidden = local.initial_state(1)
    ended = True
    while not stop.is_set():
        local.load_state_dict(shared.state_dict())
        hidden = local.initial_state(1) if ended else (hidden[0].detach(), hidden[1].detach())
        logits_l, values_l, actions, rewards = [], [], [], []
        ended = False
        for _ in range(cfg.a3c_rollout):
            batch = observation_tensors({k: obs[k][None] for k in keys}, device, keys)
            logits, value, hidden, _ = local(batch, hidden)
            action = torch.multinomial(torch.softmax(logits.detach(), -1), 1).squeeze(-1)
            obs, reward, terminated, truncated, info = env.step(int(action))
            logits_l.append(logits)
            values_l.append(value)
            actions.append(action)
            rewards.append(float(reward))
            if terminated or truncated:
                reports.put(("episode", rank, info["episode_metrics"]))
                with lock:
                    counters[2] += 1
                ended = True
                break
        steps = len(rewards)
        if ended:
            last = torch.zeros(1)
        else:
            with torch.no_grad():
                batch = observation_tensors({k: obs[k][None] for k in keys}, device, keys)
                _, last, _, _ = local(batch, hidden)
        values = torch.cat(values_l)
        r = torch.tensor(rewards).unsqueeze(1)
        dones = torch.zeros(steps, 1)
        adv, ret = gae(r, torch.cat([values.detach(), last]).unsqueeze(1), dones, cfg.gamma, cfg.gae_lambda)
        parts = a2c_loss(torch.cat(logits_l), values, torch.cat(actions), adv.squeeze(1), ret.squeeze(1),
                         cfg.entropy_coef, cfg.value_coef, reduce="sum")
        if not torch.isfinite(parts.total):
            raise TrainingError(f"A3C worker {rank}: non-finite loss {parts.floats()} at shared step {counters[0]}")
        local.zero_grad(set_to_none=True)
        parts.total.backward()
        nn.utils.clip_grad_norm_(local.parameters(), cfg.max_grad_norm)
        for lp, sp in zip(local.parameters(), shared.parameters()):
            sp.grad = lp.grad  # Hogwild: no lock, the family's way
        optimizer.step()
        with lock:
            counters[0] += steps
        if ended:
            obs = new_episode(False)


class A3CTrainer:
    """``A3CTrainer(cfg, run_dir).train()``: ``cfg.workers`` processes on one shared model."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None = None, resume: bool = False) -> None:
        self.cfg, self.run_dir = cfg, run_dir
        torch.manual_seed(cfg.seed)
        self.model_cfg = cfg.model_config()
        self.model = build_policy(self.model_cfg)
        self.model.share_memory()
        self.adam_state = shared_adam_state(self.model, cfg.amsgrad)
        self.optimizer = shared_optimizer(self.model, self.adam_state, cfg)
        self.ctx = mp.get_context("spawn")
        # steps, episodes started, episodes ended, and the episodes a window left to the run's length holds once
        # it has closed (-1: open, or a fixed window)
        self.counters = self.ctx.Array("q", 4, lock=False)
        self.counters[3] = -1
        self.lock = self.ctx.Lock()
        self.book = RunBook(cfg, run_dir)
        # the monitor's polls are its updates; R_MA's window is the workers' (counters[3])
        self.hooks = standard_hooks(cfg, rma=False, log_seconds=1.0)
        self.updates = 0
        if resume:
            self._resume()
        self.dataset = open_dataset(cfg.data)
        self.book.open(self.dataset, self.steps, resume)

    @property
    def steps(self) -> int:
        return int(self.counters[0])

    @property
    def episodes(self) -> int:
        return int(self.counters[2])

    def _start(self) -> tuple[Any, Any, list]:
        stop = self.ctx.Event()
        reports = self.ctx.Queue()
        procs = [self.ctx.Process(target=_worker, name=f"a3c-worker-{k}", daemon=True,
                                  args=(k, self.cfg, self.model, self.adam_state, self.counters, self.lock, stop,
                                        reports, os.getpid()))
                 for k in range(self.cfg.workers)]
        for p in procs:
            p.start()
        return stop, reports, procs

    def _stop(self, stop: Any, procs: list) -> None:
        stop.set()
        for p in procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5)

    def measure(self, seconds: float) -> float:
        """Steady training steps/s of all workers together, after every worker has made its first update."""
        stop, reports, procs = self._start()
        try:
            while self.steps < 2 * self.cfg.a3c_rollout * self.cfg.workers:
                self._drain(reports, procs)
                time.sleep(POLL_S)
            s0, t0 = self.steps, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                self._drain(reports, procs)
                time.sleep(POLL_S)
            return (self.steps - s0) / (time.perf_counter() - t0)
        finally:
            self._stop(stop, procs)

    def train(self) -> dict[str, Any]:
        """Start the workers and watch them: after each poll the hooks run on the steps they made
        (:mod:`mtnav.train.hooks`: the log every second, validation and checkpoints at their intervals)."""
        stop, reports, procs = self._start()
        t0, steps0 = time.perf_counter(), self.steps
        before = self.steps
        try:
            while not self.finished():
                self._drain(reports, procs)
                now, self.updates = self.steps, self.updates + 1
                run_hooks(self, Tick(before, now, {}, (now - steps0) / max(time.perf_counter() - t0, 1e-9)))
                before = now
                time.sleep(POLL_S)
        finally:
            self._stop(stop, procs)
        self._drain(reports, procs, finished=True)
        seconds = time.perf_counter() - t0
        final_val = self.validate()
        self.checkpoint()
        self.book.close()
        return self.book.finish({"steps": self.steps, "episodes": self.episodes, "seconds": seconds,
                                 "steps_per_s": (self.steps - steps0) / max(seconds, 1e-9), "val": final_val})

    # ------------------------------------------------------------------------------ what the hooks call
    def finished(self) -> bool:
        return self.book.finished(self.steps, self.episodes)

    def validate(self) -> dict[str, Any] | None:
        return self.book.validate(self.steps, self.model, self._extra)

    def checkpoint(self) -> None:
        self.book.checkpoint(self.steps, self.model, self._extra)

    def log(self, tick: Tick) -> None:
        self.book.log(self.steps, self.episodes, tick.fps)

    def _drain(self, reports: Any, procs: list, finished: bool = False) -> None:
        """Collect worker reports; stop the run when a worker failed or died."""
        while True:
            try:
                kind, rank, payload = reports.get_nowait()
            except queue.Empty:
                break
            if kind == "error":
                raise TrainingError(f"A3C worker {rank} crashed; the run stopped (last checkpoint: "
                                    f"{self.book.last_ckpt or 'none'}):\n{payload}")
            self.book.stats.add(payload)
        if finished:
            return
        for k, p in enumerate(procs):
            if p.exitcode is not None:
                raise TrainingError(f"A3C worker {k} (pid {p.pid}) exited with code {p.exitcode} before the run "
                                    f"ended; the run stopped (last checkpoint: {self.book.last_ckpt or 'none'})")

    def _extra(self) -> dict[str, Any]:
        closed = int(self.counters[3])
        return self.book.extra(self.optimizer, {"steps": self.steps, "started": int(self.counters[1]),
                                                "episodes": self.episodes, "rma_window": closed if closed >= 0 else None})

    def _resume(self) -> None:
        """Weights, Adam moments (copied into the shared tensors) and counters; A3C is not bit-reproducible."""
        def restore(payload: dict[str, Any]) -> None:
            self.model.load_state_dict(payload["state_dict"])
            saved = payload["extra"]["optimizer"]["state"]
            for i, st in enumerate(self.adam_state):
                for k, t in st.items():
                    t.copy_(saved[i][k])

        extra = self.book.resume(restore)
        if extra is not None:
            c = extra["counters"]
            self.counters[0], self.counters[1], self.counters[2] = c["steps"], c["started"], c["episodes"]
            if c.get("rma_window") is not None:
                self.counters[3] = int(c["rma_window"])
