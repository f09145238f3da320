"""What every trainer shares: the run folder, logging (TensorBoard, metrics JSONL, progress bar), validation.

Run folder: ``runs/<name>/<time>/{checkpoints,tb,metrics,config.yaml}``. TensorBoard tags follow the field
(AllenAct): ``train-metrics/success``, ``spl``, ``reward``, ``ep_length`` and the meta-ability metrics (``ssr``,
``nsnpl``, ``rep``, ``cp``) over the last episodes; ``train-losses/*``; ``train-misc/fps``, ``train-misc/episodes``,
``train-misc/rma_active``; ``valid-metrics/*`` from each validation on the **val** split.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from mtnav.contracts import META_METRICS
from mtnav.contracts.plugins import episode_metrics as plugin_metrics
from mtnav.errors import DataError, MissingFileError, MtnavError
from mtnav.env.scenes import SceneProvider
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.fileio import append_text, atomic_write_text, naming_full_disk
from mtnav.config.train import TrainConfig, TrainConfigError

TRAIN_METRICS = ("success", "spl", "reward", "ep_length")
WINDOW = 200  # episodes the train-metrics average over


class TrainingError(MtnavError, RuntimeError):
    """The run had to stop (a non-finite loss, a crashed worker); the message says why and what was kept.

    Reported as the command's error, not a traceback: a crashed worker's own traceback is in the message.
    """


def pick_device(name: str) -> torch.device:
    """The torch device of the training option ``device``; ``cuda`` without a GPU is a bad option, not a crash."""
    if name == "cuda" and not torch.cuda.is_available():
        raise TrainConfigError("training option device=cuda, but torch sees no CUDA device (use device=cpu or auto)")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def new_run_dir(cfg: TrainConfig, root: str | Path = "runs") -> Path:
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    path = Path(root) / cfg.run_name / stamp
    k = 1
    while path.exists():
        path = Path(root) / cfg.run_name / f"{stamp}_{k}"
        k += 1
    return path


def latest_run_dir(cfg: TrainConfig, root: str | Path = "runs") -> Path:
    """The newest run folder of this run name (``--resume`` without ``--run-dir``)."""
    parent = Path(root) / cfg.run_name
    runs = sorted(p for p in parent.glob("*") if (p / "config.yaml").is_file()) if parent.is_dir() else []
    if not runs:
        raise MissingFileError(f"--resume: no run of {cfg.run_name!r} under {parent} to resume; give --run-dir DIR")
    return runs[-1]


class EpisodeStats:
    """A window of the last episodes' metrics, from the vector env's ``info["episode_metrics"]``."""

    def __init__(self, window: int = WINDOW) -> None:
        self.window = window
        keys = (*TRAIN_METRICS, *META_METRICS, *(m.name for m in plugin_metrics()))  # plug-ins' metrics too
        self.values: dict[str, deque] = {k: deque(maxlen=window) for k in keys}
        self.count = 0

    def add_info(self, info: dict[str, Any]) -> int:
        mask = info.get("_episode_metrics")
        if mask is None or not mask.any():
            return 0
        ep = info["episode_metrics"]
        rows = np.flatnonzero(mask)
        for k, buf in self.values.items():
            src = ep["l"] if k == "ep_length" else ep.get(k)
            if src is not None:
                buf.extend(float(v) for v in src[rows])
        self.count += len(rows)
        return len(rows)

    def add(self, metrics: dict[str, Any]) -> None:
        for k, buf in self.values.items():
            v = metrics.get(k)
            buf.append(float("nan") if v is None else float(v))
        self.count += 1

    def means(self) -> dict[str, float]:
        out = {}
        for k, buf in self.values.items():
            vals = [v for v in buf if not math.isnan(v)]
            if vals:
                out[k] = float(np.mean(vals))
        return out

    def state_dict(self) -> dict[str, Any]:
        """The window as plain data, for a checkpoint: a resumed run's logged means then go on as the
        uninterrupted run's would, instead of restarting from an empty window."""
        return {"window": self.window, "count": self.count, "values": {k: list(buf) for k, buf in self.values.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; a metric the saved window lacks starts empty."""
        values = state["values"]
        self.count = int(state["count"])
        self.values = {k: deque((float(v) for v in values.get(k, ())), maxlen=self.window) for k in self.values}


def trim_logs(metrics_dir: Path, step: int) -> int:
    """Drop the lines of ``metrics/*.jsonl`` logged after ``step``, and any line a kill cut short.

    A resumed run continues from its checkpoint's step and logs the steps after it again; without this the logs
    would hold those steps twice, with different values. Returns how many lines were dropped.
    """
    dropped = 0
    for path in sorted(metrics_dir.glob("*.jsonl")):
        lines = path.read_text().splitlines()
        keep = []
        for line in lines:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("step"), int) and rec["step"] <= step:
                keep.append(line)
        if len(keep) != len(lines):
            dropped += len(lines) - len(keep)
            atomic_write_text(path, "".join(f"{line}\n" for line in keep))
    return dropped


class RunLogger:
    """TensorBoard scalars, one JSON line per log in ``metrics/``, and the progress bar (rank 0 only).

    ``resume``: the run continues from a checkpoint at ``start_step``; what was logged after it is dropped (from
    the JSONL logs here, from TensorBoard by its ``purge_step``), so every step is logged once. A full disk is a
    :class:`~mtnav.errors.DiskFullError` naming the log (TensorBoard's writer thread meets it first; it surfaces
    at the next scalar or at :meth:`close`).
    """

    def __init__(self, run_dir: Path | None, cfg: TrainConfig, start_step: int = 0, enabled: bool = True,
                 resume: bool = False) -> None:
        self.enabled = enabled and run_dir is not None
        self.writer = None
        self.bar = None
        if not self.enabled:
            return
        from torch.utils.tensorboard import SummaryWriter

        self.metrics_dir = run_dir / "metrics"
        self.metrics_dir.mkdir(parents=True, exist_ok=True)
        if resume:
            trim_logs(self.metrics_dir, start_step)
        purge = start_step + 1 if start_step or resume else None
        self.tb_dir = run_dir / "tb"
        with naming_full_disk(self.tb_dir):
            self.writer = SummaryWriter(str(self.tb_dir), purge_step=purge)
        total = cfg.total_steps or None
        if cfg.progress:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=start_step, unit="step", desc=f"train {cfg.run_name}",
                            dynamic_ncols=True, smoothing=0.1)

    def scalars(self, step: int, values: dict[str, float], prefix: str) -> None:
        if self.writer is not None:
            with naming_full_disk(self.tb_dir):
                for k, v in values.items():
                    if v is not None and not (isinstance(v, float) and math.isnan(v)):
                        self.writer.add_scalar(f"{prefix}/{k}", v, step)

    def line(self, name: str, record: dict[str, Any]) -> None:
        if self.enabled:
            append_text(self.metrics_dir / f"{name}.jsonl", json.dumps(record, sort_keys=True) + "\n")

    def progress(self, step: int, fps: float, episodes: int, sr: float | None) -> None:
        if self.bar is not None:
            self.bar.n = step
            self.bar.set_postfix(fps=f"{fps:.0f}", episodes=episodes, SR=f"{sr:.2f}" if sr is not None else "-",
                                 refresh=False)
            self.bar.refresh()

    def close(self) -> None:
        bar, self.bar = self.bar, None
        if bar is not None:
            bar.close()
        writer, self.writer = self.writer, None
        if writer is not None:
            with naming_full_disk(self.tb_dir):
                try:
                    writer.flush()  # raises what the writer thread met (a full disk); close() would drop it
                finally:
                    writer.close()


class Validator:
    """Greedy evaluation of a copy of the policy on the first ``val_episodes`` of each room's **val** list.

    A zero-shot model is validated, and so its best checkpoint chosen, on the episodes whose goal is a *seen*
    class only: the unseen classes are touched by the final evaluation alone (``account["unseen_left_out"]``
    counts the episodes left out).
    """

    def __init__(self, dataset: Any, cfg: TrainConfig, seed: int = 0) -> None:
        from mtnav.evaluation.runner import load_eval_episodes

        provider = SceneProvider(dataset)
        specs, self.account = load_eval_episodes(dataset, provider, "val", cfg.val_episodes)
        model = cfg.model_config()
        if model.zero_shot:
            specs, self.account["unseen_left_out"] = seen_class_episodes(specs, model.zs_split)
        self.specs = specs
        task = cfg.task_config("eval", dataclasses.replace(cfg.task.rewards, meta_ability_episodes=0))
        # maps as cells where the scenes allow it: the policy agent reads them without forming the maps
        self.env = VectorObjectNavEnv(provider, min(cfg.val_envs, len(specs)), config=task, episodes=specs,
                                      cells=None, sensors=model.sensors())
        self.zero_shot = model.zero_shot  # the view needs the model's class embeddings: set at each validation
        self.seed = seed

    def __call__(self, model: nn.Module) -> dict[str, Any]:
        from mtnav.env.aggregate import aggregate
        from mtnav.evaluation.runner import run_episodes
        from mtnav.evaluation.policy_agent import PolicyAgent

        clone = copy.deepcopy(model).cpu()
        if self.zero_shot:
            from mtnav.models.embeddings import class_embeddings_of
            from mtnav.models.zeroshot import zero_shot_view

            self.env.set_zero_shot(zero_shot_view(clone.cfg, "eval", self.env.config.zs_detector,
                                                  class_embeddings_of(clone)))
        agent = PolicyAgent(clone, self.env.num_envs, greedy=True, seed=self.seed)
        if self.env.cells:
            agent.read_cells(self.env.image_table)
        episodes = run_episodes(self.env, agent, self.seed)
        return aggregate(episodes)["summary"]


def seen_class_episodes(specs: list, split: str) -> tuple[list, int]:
    """The episodes whose goal is a seen class of the zero-shot ``split``, and how many were left out."""
    from mtnav.constants import CLASS_INDEX
    from mtnav.contracts import seen_classes

    seen = {CLASS_INDEX[c] for c in seen_classes(split)}
    kept = [s for s in specs if s.target in seen]
    if not kept:
        raise DataError(f"no validation episode has a seen class of the zero-shot split {split} as its goal")
    return kept, len(specs) - len(kept)


def better(new: dict[str, Any], best: dict[str, Any] | None) -> bool:
    """Validation ``new`` beats ``best``: higher success, then higher SPL."""
    if best is None:
        return True
    key = lambda s: (s.get("success") or 0.0, s.get("spl") or 0.0)  # noqa: E731
    return key(new) > key(best)


def write_summary(run_dir: Path, record: dict[str, Any]) -> None:
    atomic_write_text(run_dir / "metrics" / "summary.json", json.dumps(record, indent=1, sort_keys=True))
