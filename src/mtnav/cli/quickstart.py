"""``mtnav quickstart``: the main job on the built-in default data.

Builds the default dataset (the 120 real iTHOR layouts, ``thor`` source) if it is not there yet, checks it, and
draws one scene with a state's view; then trains the ``quick`` preset (the ``small`` MT model, minutes on 2 CPU
cores), evaluates its best-on-val checkpoint and the Random agent on the val split and prints the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_DATA = Path("data/ithor")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("quickstart", help="build the default dataset if missing, check it, show a scene, train the "
                                          "quick preset and evaluate it on val")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help=f"dataset folder (default: {DEFAULT_DATA})")
    p.add_argument("--scenes", nargs="+", default=None, help="build only these scenes or groups (default: all iTHOR)")
    p.add_argument("--scene", default="FloorPlan1", help="scene to draw (default: FloorPlan1)")
    p.add_argument("--out", type=Path, default=Path("out"), help="folder for the pictures (default: out/)")
    p.add_argument("--no-train", action="store_true", help="stop after the data (no training, no evaluation)")
    p.add_argument("--train-steps", type=int, default=None, metavar="N",
                   help="environment steps to train (default: the quick preset's)")
    p.add_argument("--run-dir", type=Path, default=None, metavar="DIR",
                   help="the training run's folder (default: runs/quick/<time>)")
    p.add_argument("--episodes", type=int, default=250, metavar="N",
                   help="val episodes per room type to evaluate (default: 250, as the field)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mtnav.offline.build import BuildOptions, build_dataset
    from mtnav.offline.check import check_dataset
    from mtnav.offline.reader import OfflineDataset
    from mtnav.viz.scene_map import show_scene

    report = build_dataset(args.data, BuildOptions(scenes=args.scenes), progress=True)
    print(report.summary())
    problems = [p for p in check_dataset(args.data) if p.severity == "error"]
    print(f"check: {len(problems)} error(s)" + "".join(f"\n  {p}" for p in problems[:10]))
    ds = OfflineDataset(args.data)
    scene = args.scene if args.scene in ds.scenes else ds.scenes[0]
    data = ds.open_scene(scene)
    # A state that sees a target class, so the picture shows the view cone and what it sees.
    seeing = data.class_visible.any(axis=1).nonzero()[0]
    state = data.keys[int(seeing[len(seeing) // 2])] if len(seeing) else data.keys[0]
    png = show_scene(args.data, scene, state=state, out=args.out / f"{scene}.png")
    print(f"scene {scene}: {len(data.keys)} states; drew state {state} -> {png}")
    if problems:
        return 1
    if args.no_train:
        return 0
    return _train_and_evaluate(args)


def _train_and_evaluate(args: argparse.Namespace) -> int:
    from mtnav.evaluation.results import format_table
    from mtnav.evaluation.runner import evaluate
    from mtnav.train.cli import compile_note
    from mtnav.config.train_presets import train_config
    from mtnav.train.run import train

    overrides = [f"data={args.data}"] + ([f"total_steps={args.train_steps}"] if args.train_steps else [])
    result = train(train_config("quick", overrides), args.run_dir)
    run_dir = Path(result["run_dir"])
    best = run_dir / "checkpoints" / "best.pt"
    print(f"trained the quick preset: {result['steps']} steps, {result['episodes']} episodes in "
          f"{result['seconds'] / 60:.1f} min{compile_note(result)}; run folder {run_dir}")
    for agent in (str(best), "random"):
        results = evaluate(args.data, agent=agent, split="val", episodes=args.episodes,
                           out=run_dir / "metrics" / f"eval_val_{Path(agent).stem}.json")
        print(f"\n{results['agent']} on val ({results['evaluated']} episodes)")
        print(format_table(results))
    return 0
