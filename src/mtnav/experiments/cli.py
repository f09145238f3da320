"""``mtnav experiment list | show NAME | train NAME``: the experiments behind the report, one at a time.

``train`` runs one (experiment, seed) under a report preset's budget into the report folder, where ``mtnav report``
then finds it; it can be launched under ``torchrun`` (rank 0 evaluates).
"""

from __future__ import annotations

import argparse

from mtnav.errors import MissingFileError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="list, show or train the experiments of the paper's tables")
    sp = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    sp.add_parser("list", help="the experiments and report presets shipped with mtnav").set_defaults(func=run_list)
    show = sp.add_parser("show", help="an experiment's file and the training config it makes under a preset")
    show.add_argument("name", metavar="EXPERIMENT")
    show.add_argument("--budget", default="quick", metavar="PRESET", help="report preset (default: quick)")
    show.set_defaults(func=run_show)
    tr = sp.add_parser("train", help="train (or resume) and evaluate one experiment at one seed")
    tr.add_argument("name", metavar="EXPERIMENT")
    tr.add_argument("--budget", default="quick", metavar="PRESET", help="report preset (default: quick)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--out", default=None, metavar="DIR", help="report folder (default: reports/PRESET)")
    tr.add_argument("--embeddings", default=None, metavar="GLOVE|minilm",
                    help="class embeddings (zero-shot experiments)")
    tr.add_argument("--free-cells", default=None, metavar="FILE",
                    help="JSON {scene: [[x, z], ...]} of RoboTHOR cells known to be free (e.g. your RoboTHOR "
                         "episodes' cells): its interior walls are rebuilt from them (as by mtnav data build "
                         "--free-cells), in the dataset folder's _walls twin; without it RoboTHOR has no interior "
                         "walls")
    tr.set_defaults(func=run_train)


def run_list(args: argparse.Namespace) -> int:
    from mtnav.experiments.spec import budget_names, experiment_names, load_budget, load_experiment

    print("experiments:")
    for name in experiment_names():
        e = load_experiment(name)
        print(f"  {name:<20} {e.dataset:<9} model {e.model:<12} {e.description}")
    print("report presets:")
    for name in budget_names():
        b = load_budget(name)
        print(f"  {name:<8} seeds {','.join(map(str, b.seeds))}: {b.description}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mtnav.experiments.runner import train_config_for
    from mtnav.config.train import show_config
    from mtnav.experiments.spec import load_budget, load_experiment

    exp, budget = load_experiment(args.name), load_budget(args.budget)
    print(f"# {exp.source}")
    print(Path(exp.source).read_text().rstrip())
    if exp.trains:
        cfg = train_config_for(exp, budget, 0, Path("reports") / budget.name, embeddings="GLOVE_OR_MINILM")
        print(f"\n# training config under report preset {budget.name!r} (seed 0)")
        print(show_config(cfg).rstrip())
    return 0


def run_train(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from mtnav.experiments.runner import run_job
    from mtnav.experiments.spec import load_budget
    from mtnav.experiments.schedule import prepare_datasets

    budget = load_budget(args.budget).with_free_cells(args.free_cells)
    out = Path(args.out) if args.out else Path("reports") / budget.name
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:  # under torchrun the ranks must not build side by side
        for name, spec in budget.datasets.items():
            if not spec.folder(out).is_dir():
                raise MissingFileError(f"dataset {name} ({spec.folder(out)}) is missing: build it before torchrun, "
                                        f"e.g. `mtnav data build --out {spec.folder(out)}`")
    else:
        prepare_datasets(budget, out)
    res = run_job(args.name, args.seed, budget.source, str(out), record=args.name == budget.figure_experiment,
                  embeddings=args.embeddings, free_cells=args.free_cells)
    print(f"{args.name} seed {args.seed}: {res['action']}" + (f"; results {res['eval']}" if "eval" in res else ""))
    return 0
