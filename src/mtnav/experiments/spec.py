"""Experiments and budgets as YAML files: what one row of the paper's tables is, and how hard to train it.

An **experiment** (``files/<name>.yaml``) is one row: a model preset with its options, the dataset it trains and
is evaluated on, and any training option of its own (keys ``description``, ``dataset``, ``model``,
``model_overrides``, ``train_overrides``). A **budget** (``budgets/<name>.yaml``: ``smoke``, ``quick``, ``paper``)
says how every experiment is run for a report: the seeds, the datasets (folder, scenes, evaluated split and
episodes), the training preset with the options that cap it, and which experiments the report needs.

A name is looked up among the files shipped with mtnav; a path to a ``.yaml`` file is read as is, so a researcher
adds an experiment or a budget by writing one file. Unknown keys and wrong types are errors naming file and key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from mtnav.errors import MtnavError
from mtnav.config.model import ConfigError
from mtnav.config.model_presets import preset_config


class ExperimentError(MtnavError, ValueError):
    """A malformed or unknown experiment or budget file; the message names the file and key."""


EXPERIMENT_KEYS = {"description", "dataset", "model", "model_overrides", "train_overrides"}
BUDGET_KEYS = {"description", "seeds", "jobs", "datasets", "train", "eval", "experiments", "figure_experiment",
               "first_seed_only", "seed_counts", "experiment_options", "plan", "stages"}
PLAN_KEYS = {"steps", "rates"}
DATASET_KEYS = {"path", "scenes", "split", "episodes", "lists", "selection_overlap"}
TRAIN_KEYS = {"preset", "options", "model_options"}
EVAL_KEYS = {"record_episodes"}


@dataclass(frozen=True)
class Experiment:
    """One row of the paper's tables: a model preset, its options, and the dataset it runs on."""

    name: str
    description: str
    dataset: str
    model: str
    model_overrides: dict[str, Any] = field(default_factory=dict)
    train_overrides: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    @property
    def trains(self) -> bool:
        """Random has nothing to train: it is only evaluated."""
        return preset_config(self.model, as_items(self.model_overrides)).agent == "thinking"

    @property
    def zero_shot(self) -> bool:
        """MT-ZS needs a class-embedding source to be built."""
        return bool(preset_config(self.model, as_items(self.model_overrides)).zero_shot)


WALLS_SUFFIX = "_walls"  # the folder of a RoboTHOR dataset built with its interior walls


@dataclass(frozen=True)
class DatasetSpec:
    """A dataset a budget uses: its folder (``{out}`` = the report folder), scenes to build, what is evaluated."""

    name: str
    path: str
    scenes: tuple[str, ...] | None
    split: str
    episodes: int | None  # first N of each room type's list; None = all
    lists: str | None = None  # a folder of the field's released lists to evaluate instead of the dataset's own
    selection_overlap: str | None = None  # why a budget reports on the split its checkpoints are chosen on
    free_cells: str | None = None  # RoboTHOR cells known to be free, its interior walls rebuilt from them

    def folder(self, out: Path) -> Path:
        return Path(self.path.replace("{out}", str(out)))

    @property
    def has_robothor(self) -> bool:
        """Whether the dataset builds RoboTHOR scenes (whose interior walls need known-free cells)."""
        from mtnav.constants import ROBOTHOR_TRAIN, ROBOTHOR_VAL
        from mtnav.offline.build_options import SCENE_GROUPS

        robothor = set(ROBOTHOR_TRAIN + ROBOTHOR_VAL)
        return any(n in robothor for s in self.scenes or () for n in SCENE_GROUPS.get(s, (s,)))


def check_selection(path: Path, exp: Experiment, ds: DatasetSpec) -> None:
    """Refuse a budget that would report a trained experiment on the episodes its checkpoint is chosen on.

    Training chooses ``best.pt`` on the first ``val_episodes`` of each *val* list; a dataset reported on ``split:
    val`` would score those same episodes (RoboTHOR's reported apartments are its test split for this reason:
    :data:`mtnav.constants.ROBOTHOR_REPORT`). A study that reports val figures by design says why in
    ``selection_overlap``."""
    if exp.trains and ds.split == "val" and not ds.selection_overlap:
        raise ExperimentError(f"{path}: experiment {exp.name!r} is reported on the val split of dataset {ds.name!r}, "
                              "the episodes its checkpoint is chosen on: report on 'split: test' (RoboTHOR's "
                              "reported apartments are its test split), or say why in 'selection_overlap'")


@dataclass(frozen=True)
class Budget:
    """How a report runs every experiment (a report preset)."""

    name: str
    description: str
    seeds: tuple[int, ...]
    jobs: int
    datasets: dict[str, DatasetSpec]
    train_preset: str
    train_options: dict[str, Any]
    model_options: dict[str, Any]
    experiments: tuple[str, ...]
    figure_experiment: str
    record_episodes: int
    first_seed_only: tuple[str, ...] = ()  # experiments run at the first seed only (a smaller budget)
    seed_counts: dict[str, int] = field(default_factory=dict)  # experiment -> run at its first N seeds only
    # experiment -> training or model options applied after everything else (e.g. a longer run for one row)
    experiment_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    # the compute plan's guesses (mtnav.experiments.plan): expected env steps a run and env steps/s of one job,
    # per experiment or under "default"
    plan_steps: dict[str, int] = field(default_factory=dict)
    plan_rates: dict[str, float] = field(default_factory=dict)
    # groups of experiments run one group after the other, each seed by seed: the rows that decide the most claims
    # first, all their seeds, before the next group starts; experiments in no group run after the last
    stages: tuple[tuple[str, ...], ...] = ()
    source: str = ""

    def stage_of(self, experiment: str) -> int:
        """The place of ``experiment``'s group in :attr:`stages` (after every group: in none)."""
        return next((i for i, group in enumerate(self.stages) if experiment in group), len(self.stages))

    @property
    def free_cells(self) -> str | None:
        """The known-free cells file RoboTHOR's walls are rebuilt from (None: built without interior walls)."""
        return next((d.free_cells for d in self.datasets.values() if d.free_cells), None)

    def with_free_cells(self, free_cells: str | Path | None) -> "Budget":
        """This budget with RoboTHOR's interior walls rebuilt from ``free_cells`` (``mtnav data build
        --free-cells``): each dataset with RoboTHOR scenes moves to its folder's ``_walls`` twin, so the wall-less
        one is neither refused nor overwritten; runs trained on either are told apart by the dataset fingerprint."""
        if free_cells is None:
            return self
        return replace(self, datasets={n: replace(d, path=d.path + WALLS_SUFFIX, free_cells=str(free_cells))
                                       if d.has_robothor else d for n, d in self.datasets.items()})

    def seeds_of(self, experiment: str) -> tuple[int, ...]:
        if experiment in self.first_seed_only:
            return self.seeds[:1]
        return self.seeds[:self.seed_counts.get(experiment, len(self.seeds))]


# ------------------------------------------------------------------------------------------------------ files
def _package_files(folder: str) -> dict[str, Path]:
    root = resources.files("mtnav.experiments").joinpath(folder)
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml")}


def experiment_names() -> list[str]:
    return sorted(_package_files("files"))


def budget_names() -> list[str]:
    return sorted(_package_files("budgets"))


def _locate(name: str, folder: str, what: str) -> Path:
    path = Path(name)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ExperimentError(f"{what} file {path} does not exist")
        return path
    known = _package_files(folder)
    if name not in known:
        raise ExperimentError(f"unknown {what} {name!r}; known: {', '.join(sorted(known))} (or a path to a .yaml file)")
    return known[name]


def _read_yaml(path: Path, allowed: set[str], what: str) -> dict[str, Any]:
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ExperimentError(f"{path}: not readable YAML ({e})") from None
    if not isinstance(data, dict):
        raise ExperimentError(f"{path}: a {what} file must be a mapping")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ExperimentError(f"{path}: unknown key(s) {', '.join(unknown)} (a {what} has {', '.join(sorted(allowed))})")
    return data


def _need(data: dict, key: str, kind: type | tuple[type, ...], path: Path, default: Any = ...) -> Any:
    if key not in data or data[key] is None:
        if default is ...:
            raise ExperimentError(f"{path}: key {key!r} is missing")
        return default
    value = data[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ExperimentError(f"{path}: key {key!r} must be {getattr(kind, '__name__', kind)}, got {value!r}")
    return value


def as_items(options: dict[str, Any]) -> list[str]:
    """``{"zs_split": "14/8"}`` -> ``["zs_split=14/8"]`` (lists as ``a,b``), the form every config parser takes."""
    out = []
    for key, value in options.items():
        if isinstance(value, (list, tuple)):
            value = ",".join(map(str, value))
        elif isinstance(value, bool):
            value = str(value).lower()
        out.append(f"{key}={value}")
    return out


def load_experiment(name: str) -> Experiment:
    """The experiment called ``name`` (shipped with mtnav) or in the YAML file ``name``."""
    path = _locate(name, "files", "experiment")
    data = _read_yaml(path, EXPERIMENT_KEYS, "experiment")
    exp = Experiment(
        name=path.stem, description=str(_need(data, "description", str, path, path.stem)),
        dataset=_need(data, "dataset", str, path), model=_need(data, "model", str, path),
        model_overrides=dict(_need(data, "model_overrides", dict, path, {})),
        train_overrides=dict(_need(data, "train_overrides", dict, path, {})), source=str(path))
    try:
        preset_config(exp.model, as_items(exp.model_overrides))
    except ConfigError as e:
        raise ExperimentError(f"{path}: {e}") from None
    return exp


def _stages(stages: list, path: Path) -> tuple[tuple[str, ...], ...]:
    """The budget's ``stages``: a list of non-empty lists of experiment names, each name in one group at most."""
    if not all(isinstance(g, list) and g and all(isinstance(e, str) for e in g) for g in stages):
        raise ExperimentError(f"{path}: key 'stages' must be a list of non-empty lists of experiment names, "
                              f"got {stages!r}")
    names = [e for g in stages for e in g]
    twice = next((e for e in names if names.count(e) > 1), None)
    if twice:
        raise ExperimentError(f"{path}: 'stages' names {twice!r} in more than one place")
    return tuple(tuple(g) for g in stages)


def load_budget(name: str) -> Budget:
    """The budget (report preset) called ``name`` or in the YAML file ``name``; its experiments are checked too."""
    path = _locate(name, "budgets", "report preset")
    data = _read_yaml(path, BUDGET_KEYS, "report preset")
    seeds = _need(data, "seeds", list, path)
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ExperimentError(f"{path}: key 'seeds' must be a non-empty list of integers >= 0, got {seeds!r}")
    datasets = {}
    for dname, spec in _need(data, "datasets", dict, path).items():
        where = path.with_name(f"{path.name}:datasets.{dname}")
        if not isinstance(spec, dict):
            raise ExperimentError(f"{where}: must be a mapping")
        unknown = sorted(set(spec) - DATASET_KEYS)
        if unknown:
            raise ExperimentError(f"{where}: unknown key(s) {', '.join(unknown)}")
        scenes = _need(spec, "scenes", list, where, None)
        split = _need(spec, "split", str, where)
        if split not in ("val", "test"):
            raise ExperimentError(f"{where}: key 'split' must be val or test, got {split!r}")
        datasets[dname] = DatasetSpec(dname, _need(spec, "path", str, where), tuple(scenes) if scenes else None,
                                      split, _need(spec, "episodes", int, where, None),
                                      _need(spec, "lists", str, where, None),
                                      _need(spec, "selection_overlap", str, where, None))
    train = _need(data, "train", dict, path)
    unknown = sorted(set(train) - TRAIN_KEYS)
    if unknown:
        raise ExperimentError(f"{path}: unknown key(s) under 'train': {', '.join(unknown)}")
    ev = _need(data, "eval", dict, path, {})
    unknown = sorted(set(ev) - EVAL_KEYS)
    if unknown:
        raise ExperimentError(f"{path}: unknown key(s) under 'eval': {', '.join(unknown)}")
    plan = _need(data, "plan", dict, path, {})
    unknown = sorted(set(plan) - PLAN_KEYS)
    if unknown:
        raise ExperimentError(f"{path}: unknown key(s) under 'plan': {', '.join(unknown)} (it has steps, rates)")
    for key in PLAN_KEYS:
        for e, v in (plan.get(key) or {}).items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or v <= 0:
                raise ExperimentError(f"{path}: 'plan.{key}' gives {e!r} {v!r}; want a number > 0")
    jobs = _need(data, "jobs", int, path, 1)
    if jobs < 1:
        raise ExperimentError(f"{path}: key 'jobs' must be >= 1, got {jobs}")
    budget = Budget(
        name=path.stem, description=str(_need(data, "description", str, path, "")), seeds=tuple(seeds), jobs=jobs,
        datasets=datasets, train_preset=_need(train, "preset", str, path),
        train_options=dict(_need(train, "options", dict, path, {})),
        model_options=dict(_need(train, "model_options", dict, path, {})),
        experiments=tuple(_need(data, "experiments", list, path)),
        figure_experiment=_need(data, "figure_experiment", str, path, "mt"),
        record_episodes=_need(ev, "record_episodes", int, path, 10),
        first_seed_only=tuple(_need(data, "first_seed_only", list, path, [])),
        seed_counts=dict(_need(data, "seed_counts", dict, path, {})),
        experiment_options=dict(_need(data, "experiment_options", dict, path, {})),
        plan_steps={k: int(v) for k, v in (plan.get("steps") or {}).items()},
        plan_rates={k: float(v) for k, v in (plan.get("rates") or {}).items()},
        stages=_stages(_need(data, "stages", list, path, []), path), source=str(path))
    for key, names in (("first_seed_only", budget.first_seed_only), ("seed_counts", budget.seed_counts),
                       ("stages", [e for group in budget.stages for e in group]),
                       ("experiment_options", budget.experiment_options),
                       ("plan.steps", {k: 0 for k in budget.plan_steps if k != "default"}),
                       ("plan.rates", {k: 0 for k in budget.plan_rates if k != "default"})):
        stray = [e for e in names if e not in budget.experiments]
        if stray:
            raise ExperimentError(f"{path}: {key!r} names {stray[0]!r}, which is not one of 'experiments'")
    bad = {e: n for e, n in budget.seed_counts.items() if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1)}
    if bad:
        e, n = next(iter(bad.items()))
        raise ExperimentError(f"{path}: 'seed_counts' gives {e!r} {n!r} seeds; want an integer >= 1")
    for e, opts in budget.experiment_options.items():
        if not isinstance(opts, dict) or not opts:
            raise ExperimentError(f"{path}: 'experiment_options' gives {e!r} {opts!r}; want a mapping of options")
    for name in budget.experiments:
        exp = load_experiment(name)
        if exp.dataset not in datasets:
            raise ExperimentError(f"{path}: experiment {name!r} runs on dataset {exp.dataset!r}, which 'datasets' "
                                  f"does not define ({', '.join(datasets)})")
        check_selection(path, exp, datasets[exp.dataset])
    if budget.figure_experiment not in budget.experiments:
        raise ExperimentError(f"{path}: key 'figure_experiment' ({budget.figure_experiment!r}) is not one of "
                              "'experiments'")
    return budget
