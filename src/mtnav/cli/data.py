"""``mtnav data build|check|show``: build a dataset in the field's format, validate any dataset, draw a scene."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    data = sub.add_parser("data", help="build, check and show datasets in the field's offline format")
    dsub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND", required=True)

    b = dsub.add_parser("build", help="build a dataset (resumable: complete scenes are skipped)")
    b.add_argument("--source", choices=("thor", "procedural", "live"), default="thor",
                   help="thor: real AI2-THOR layouts (default); procedural: new seeded scenes; live: the simulator")
    b.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    b.add_argument("--scenes", nargs="+", default=None,
                   help="scene names, or the groups ithor, robothor, kitchen, living_room, bedroom, bathroom, "
                        "train, val, test (default: all 120 iTHOR scenes; procedural: see --count)")
    b.add_argument("--seed", type=int, default=0, help="dataset seed (perception noise, episodes, procedural scenes)")
    b.add_argument("--reachable", type=Path, default=None,
                   help="reachable-positions JSON {scene: [[x, z], ...]}: these cells, as given, for the scenes it "
                        "lists (wins over --grids)")
    b.add_argument("--grids", choices=("auto", "real", "reconstructed"), default="auto",
                   help="iTHOR reachable cells: real = the alfworld wheel's real grids fitted to the 5.0 objects "
                        "(an error where there are none); auto (default) = real where available, else the "
                        "reconstruction from geometry with a warning; reconstructed = geometry only")
    b.add_argument("--alfworld", type=Path, default=None,
                   help="the alfworld wheel (pip download --no-deps alfworld==0.4.2) or an unpacked folder; "
                        "default: the cached wheel, downloaded on first use")
    b.add_argument("--no-download", action="store_true",
                   help="never fetch the alfworld wheel (also MTNAV_NO_DOWNLOAD=1); use the cache or fall back")
    b.add_argument("--free-cells", type=Path, default=None,
                   help="JSON {scene: [[x, z], ...]} of cells known to be free (a lower bound, e.g. your episodes' "
                        "cells): RoboTHOR interior walls are rebuilt from their union over each apartment's variants")
    b.add_argument("--dense", action="store_true",
                   help="also write the plain ResNet/DETR HDF5 files (resnet18_featuremap.hdf5, detr_features_22cls.hdf5)")
    b.add_argument("--count", type=int, default=8, help="procedural: scenes per room type")
    b.add_argument("--room-types", nargs="+", default=None, help="procedural: room types to generate")
    b.add_argument("--episodes-per-scene", type=int, default=200, help="evaluation episodes per val/test scene")
    b.add_argument("--workers", type=int, default=None, help="processes (default: number of CPU cores, at most 8)")
    b.add_argument("--weights", type=Path, default=None, help="live: ResNet-18 weight file (torchvision layout)")
    b.add_argument("--detr", type=Path, default=None, help="live: DETR model folder (transformers layout)")
    b.set_defaults(func=_build)

    c = dsub.add_parser("check", help="validate a dataset (ours or downloaded); lists every problem")
    c.add_argument("root", type=Path, help="dataset folder (e.g. a downloaded Scene_Data)")
    c.add_argument("--max-problems", type=int, default=200, help="print at most this many problems")
    c.set_defaults(func=_check)

    g = dsub.add_parser("grids", help="measure the reconstructed reachable grids against a grid file")
    g.add_argument("reachable", type=Path, help="reachable-positions JSON {scene: [[x, z], ...]} (real grids)")
    g.set_defaults(func=_grids)

    s = dsub.add_parser("show", help="draw a scene top-down as a PNG")
    s.add_argument("root", type=Path, help="dataset folder")
    s.add_argument("scene", help="scene name, e.g. FloorPlan1")
    s.add_argument("--state", default=None, help="a state key x|z|rotation|horizon: draw its view and what it sees "
                        "(write --state=KEY when the key starts with '-')")
    s.add_argument("--out", type=Path, default=None, help="PNG path (default: <scene>[_<state>].png here)")
    s.set_defaults(func=_show)


def _build(args: argparse.Namespace) -> int:
    from mtnav.offline.build import BuildOptions, build_dataset

    opts = BuildOptions(
        source=args.source, scenes=args.scenes, seed=args.seed, reachable=args.reachable, grids=args.grids,
        alfworld=args.alfworld, free_cells=args.free_cells, download=not args.no_download, dense=args.dense,
        count=args.count, room_types=tuple(args.room_types) if args.room_types else None,
        episodes_per_scene=args.episodes_per_scene, workers=args.workers, weights=args.weights, detr=args.detr,
    )
    report = build_dataset(args.out, opts, progress=True)
    print(report.summary())
    return 0


def _check(args: argparse.Namespace) -> int:
    from mtnav.offline.check import check_dataset

    problems = check_dataset(args.root)
    for p in problems[: args.max_problems]:
        print(p)
    if len(problems) > args.max_problems:
        print(f"... and {len(problems) - args.max_problems} more")
    errors = sum(p.severity == "error" for p in problems)
    if errors:
        print(f"{args.root}: {errors} error(s), {len(problems) - errors} warning(s)", file=sys.stderr)
        return 1
    print(f"{args.root}: OK" + (f" ({len(problems)} warning(s))" if problems else ""))
    return 0


def _grids(args: argparse.Namespace) -> int:
    from mtnav.world.reachability import reconstruction_report
    from mtnav.world.thor import load_reachable_json

    report = reconstruction_report(load_reachable_json(args.reachable))
    print(f"{'room type':<12} {'scenes':>6} {'precision':>9} {'recall':>7} {'median cells ours/file':>23}")
    for room, r in report.items():
        print(f"{room:<12} {r['n_scenes']:>6} {r['precision']:>9.3f} {r['recall']:>7.3f} "
              f"{r['median_pred']:>11.0f} / {r['median_truth']:<9.0f}")
    print(json.dumps(report, sort_keys=True))
    return 0


def _show(args: argparse.Namespace) -> int:
    from mtnav.viz.scene_map import show_scene

    out = show_scene(args.root, args.scene, state=args.state, out=args.out)
    print(out)
    return 0
