"""Running one experiment at one seed under a budget: train (or reuse, or resume) its run, then evaluate it.

Everything lands under the report folder ``OUT`` where the report looks for it::

    OUT/runs/<experiment>/seed<k>/      the training run (config.yaml, checkpoints/best.pt, ...), experiment.json
    OUT/evals/<experiment>/seed<k>.json the evaluation of its best-on-val checkpoint (mtnav eval's results JSON)

A run folder that exists is reused only if it is the same experiment: its model config must equal the one the
experiment builds (thinkings, class split, sizes, ...) and it must have been trained on the same dataset (the
fingerprint in ``experiment.json``); anything else is an error naming the folder and what differs — never silently
mixed into a table. A run that stopped early is resumed from its last checkpoint, and a finished run that the
budget's stopping rule would not have stopped yet (the rule was lengthened since) is extended from its last one;
both then go on under the budget's rule. An evaluation is reused only if it was made from the same checkpoint file
(sha256), dataset, split and episode count.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mtnav.experiments.spec import Budget, Experiment, ExperimentError, as_items, load_experiment
from mtnav.fileio import atomic_write_text, run_lock


class MissingRunError(ExperimentError):
    """A report was asked to reuse a run that does not exist or did not finish."""


@dataclass(frozen=True)
class Job:
    """One (experiment, seed) of a report."""

    experiment: str
    seed: int

    @property
    def label(self) -> str:
        return f"{self.experiment} seed {self.seed}"


def run_dir(out: Path, job: Job) -> Path:
    return out / "runs" / job.experiment / f"seed{job.seed}"


def eval_path(out: Path, job: Job) -> Path:
    return out / "evals" / job.experiment / f"seed{job.seed}.json"


def recorded_path(out: Path, job: Job) -> Path:
    return out / "evals" / job.experiment / f"seed{job.seed}_recorded.json"


def train_config_for(exp: Experiment, budget: Budget, seed: int, out: Path, threads: int = 0,
                     embeddings: str | None = None) -> Any:
    """The :class:`~mtnav.config.train.TrainConfig` of ``exp`` at ``seed`` under ``budget``.

    ``embeddings`` (a GloVe file or ``minilm``) is the class-embedding source of zero-shot experiments.
    """
    from mtnav.config.train_presets import train_config

    data = budget.datasets[exp.dataset].folder(out)
    items = [f"model={exp.model}", f"name={exp.name}", f"seed={seed}", f"data={data}", "progress=false",
             f"threads={threads}", *as_items(budget.train_options), *as_items(budget.model_options),
             *as_items(exp.model_overrides), *as_items(exp.train_overrides),
             *as_items(budget.experiment_options.get(exp.name, {}))]
    if exp.zero_shot:
        if not embeddings:
            raise ExperimentError(f"experiment {exp.name!r} is zero-shot: give the class embeddings "
                                  "(--embeddings GLOVE.hdf5|GLOVE.txt|minilm)")
        items.append(f"embeddings={embedding_source(embeddings)}")
    return train_config(budget.train_preset, items)


LENGTH_OPTIONS = ("total_steps", "min_steps", "plateau_window", "plateau_delta")  # how long a run trains


def length_config(budget: Budget, experiment: str) -> Any:
    """The training options of ``experiment``'s runs under ``budget`` (without its model or data): enough to know
    how long they train."""
    from mtnav.config.train_presets import train_config

    exp = load_experiment(experiment)
    return train_config(budget.train_preset, [*as_items(budget.train_options), *as_items(exp.train_overrides),
                                              *as_items(budget.experiment_options.get(experiment, {}))])


def read_summary(folder: Path) -> dict[str, Any] | None:
    """A run's ``metrics/summary.json`` (None: not finished, or unreadable)."""
    try:
        summary = json.loads((folder / "metrics" / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def stopped_short(summary: dict[str, Any], cfg: Any) -> bool:
    """Whether a finished run stopped before ``cfg``'s length and stopping rule would have stopped it: it stopped
    on a plateau that the rule no longer calls one (a larger ``min_steps``, a longer window), or at a smaller
    ``total_steps``. A run the rule would have stopped earlier cannot be shortened and counts as finished."""
    steps = int(summary.get("steps") or 0)
    if cfg.total_steps and steps >= cfg.total_steps:
        return False
    stop = summary.get("stop") or {}
    if stop.get("reason") == "plateau":
        curve = [(int(s), float(sr)) for s, sr in stop.get("val_curve", [])]
        return not cfg.plateau_rule().reached(curve)
    return stop.get("reason") == "total_steps" and cfg.total_steps > steps


def embedding_source(value: str) -> str:
    """``minilm`` as is; a file as its absolute path, so a run folder names the file it used wherever it is read."""
    return value if value == "minilm" else str(Path(value).resolve())


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _model_differences(saved: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    keys = sorted(set(saved) | set(wanted))
    return [f"{k}={saved.get(k)!r} (the experiment needs {wanted.get(k)!r})" for k in keys if saved.get(k) != wanted.get(k)]


def check_run(folder: Path, exp: Experiment, cfg: Any, fingerprint: str) -> None:
    """Refuse a run folder that holds another experiment, class split or dataset than ``exp`` under ``cfg``."""
    from mtnav.config.train import read_config

    saved = read_config(folder / "config.yaml")
    diffs = _model_differences(saved.model_config().to_dict(), cfg.model_config().to_dict())
    if diffs:
        raise ExperimentError(f"{folder}: this run was trained with another model than experiment {exp.name!r}: "
                              + "; ".join(diffs[:4]) + f" (move {folder} away to train the experiment afresh)")
    marker = folder / "experiment.json"
    if not marker.is_file():
        raise ExperimentError(f"{folder}: no experiment.json, so its dataset cannot be checked; train it with "
                              "`mtnav experiment train` or remove the folder")
    try:
        info = json.loads(marker.read_text())
        got = info["dataset_fingerprint"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ExperimentError(f"{marker}: unreadable ({type(e).__name__}: {e})") from None
    if got != fingerprint:
        raise ExperimentError(f"{folder}: trained on another dataset (fingerprint {got}, the report's "
                              f"{exp.dataset} dataset is {fingerprint}, {cfg.data})")


def run_state(folder: Path) -> str:
    """``missing`` (no run), ``partial`` (started, no final summary) or ``done``."""
    if not (folder / "config.yaml").is_file():
        return "missing"
    if (folder / "metrics" / "summary.json").is_file() and (folder / "checkpoints" / "best.pt").is_file():
        return "done"
    return "partial"


def preflight(exp: Experiment, budget: Budget, job: Job, out: Path, fingerprint: str, allow_train: bool,
              embeddings: str | None = None) -> str:
    """What ``job`` needs (``train``, ``resume``, ``extend``, ``eval`` or ``reuse``), checking a run it would
    reuse. Without ``allow_train`` a finished run that stopped short is used as it is."""
    ds = budget.datasets[exp.dataset]
    if not exp.trains:
        key = _eval_key(None, fingerprint, ds.split, ds.episodes, ds.lists)
        return "reuse" if _eval_current(eval_path(out, job), key) else "eval"
    folder = run_dir(out, job)
    state = run_state(folder)
    if state != "missing":
        cfg = train_config_for(exp, budget, job.seed, out, embeddings=embeddings)
        check_run(folder, exp, cfg, fingerprint)
        if state == "done" and allow_train and stopped_short(read_summary(folder) or {}, cfg):
            return "extend"
    if state != "done" and not allow_train:
        raise MissingRunError(f"{job.label}: no finished run at {folder} ({state}), and --no-train forbids "
                              "training it")
    if state == "missing":
        return "train"
    if state == "partial":
        return "resume"
    best = folder / "checkpoints" / "best.pt"
    key = _eval_key(best, fingerprint, ds.split, ds.episodes, ds.lists)
    return "reuse" if _eval_current(eval_path(out, job), key) else "eval"


def _eval_key(checkpoint: Path | None, fingerprint: str, split: str, episodes: int | None,
              lists: str | None = None) -> dict[str, Any]:
    """What an evaluation was made from; a stored one is reused only when this matches."""
    key = {"checkpoint_sha256": _sha256(checkpoint) if checkpoint else None, "dataset_fingerprint": fingerprint,
           "split": split, "episodes_per_room": episodes}
    return {**key, "lists": str(Path(lists).resolve())} if lists else key


def _eval_current(path: Path, key: dict[str, Any]) -> bool:
    if not path.is_file():
        return False
    try:
        return json.loads(path.read_text()).get("report_key") == key
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
        return False


def run_job(experiment: str, seed: int, budget_name: str, out: str, allow_train: bool = True, threads: int = 0,
            record: bool = False, embeddings: str | None = None, free_cells: str | None = None) -> dict[str, Any]:
    """Train (or reuse/resume) and evaluate one (experiment, seed); returns what was done and where it lies.

    A top-level function of plain arguments, so a report can run jobs in worker processes (``free_cells``: the
    budget's RoboTHOR walls, :meth:`~mtnav.experiments.spec.Budget.with_free_cells`).
    """
    import torch

    from mtnav.experiments.spec import load_budget
    from mtnav.offline.manifest import dataset_fingerprint

    if threads:
        torch.set_num_threads(threads)
    rank0 = int(os.environ.get("RANK", "0")) == 0
    t0 = time.perf_counter()
    out_dir, exp, job = Path(out), load_experiment(experiment), Job(experiment, seed)
    budget = load_budget(budget_name).with_free_cells(free_cells)
    data = budget.datasets[exp.dataset].folder(out_dir)
    fingerprint = dataset_fingerprint(data)
    with contextlib.ExitStack() as stack:
        if exp.trains and rank0:  # one writer per run folder: a run another process trains is refused, naming it
            stack.enter_context(run_lock(run_dir(out_dir, job), "mtnav report"))
        action = preflight(exp, budget, job, out_dir, fingerprint, allow_train, embeddings)
        return _run_job(exp, budget, job, out_dir, data, fingerprint, action, threads, record, embeddings, rank0, t0)


def _run_job(exp: Experiment, budget: Budget, job: Job, out_dir: Path, data: Any, fingerprint: str, action: str,
             threads: int, record: bool, embeddings: str | None, rank0: bool, t0: float) -> dict[str, Any]:
    from mtnav.evaluation.results import write_results
    from mtnav.evaluation.runner import evaluate
    from mtnav.train.run import train

    experiment, seed = job.experiment, job.seed
    done: dict[str, Any] = {"experiment": experiment, "seed": seed, "action": action}
    checkpoint: Path | None = None
    if exp.trains:
        folder = run_dir(out_dir, job)
        if action in ("train", "resume", "extend"):
            cfg = train_config_for(exp, budget, seed, out_dir, threads, embeddings)
            folder.mkdir(parents=True, exist_ok=True)
            if rank0:
                atomic_write_text(folder / "experiment.json", json.dumps(
                    {"experiment": exp.name, "source": exp.source, "budget": budget.name, "seed": seed,
                     "dataset": exp.dataset, "dataset_fingerprint": fingerprint}, indent=1) + "\n")
            lengths = {k: getattr(cfg, k) for k in LENGTH_OPTIONS}  # a resumed run goes on under the budget's rule
            result = train(cfg, folder, resume=action != "train", changed={"threads": threads, **lengths})
            done["train_steps"], done["train_seconds"] = result["steps"], result["seconds"]
            if not rank0:
                return done  # under torchrun rank 0 evaluates
        checkpoint = folder / "checkpoints" / "best.pt"
    agent = str(checkpoint) if checkpoint else exp.model
    ds = budget.datasets[exp.dataset]
    path = eval_path(out_dir, job)
    if action != "reuse":
        results = evaluate(data, agent=agent, split=ds.split, lists=ds.lists, episodes=ds.episodes, seed=seed)
        results["report_key"] = _eval_key(checkpoint, fingerprint, ds.split, ds.episodes, ds.lists)
        results["experiment"] = {"name": exp.name, "description": exp.description, "seed": seed,
                                 "run_dir": str(run_dir(out_dir, job)) if checkpoint else None}
        write_results(path, results)
    if record and checkpoint is not None:
        rec = recorded_path(out_dir, job)
        key = _eval_key(checkpoint, fingerprint, ds.split, budget.record_episodes, ds.lists)
        if not _eval_current(rec, key):
            results = evaluate(data, agent=agent, split=ds.split, lists=ds.lists, episodes=budget.record_episodes,
                               seed=seed, record=True)
            results["report_key"] = key
            write_results(rec, results)
        done["recorded"] = str(rec)
    done["eval"] = str(path)
    done["seconds"] = time.perf_counter() - t0
    return done
