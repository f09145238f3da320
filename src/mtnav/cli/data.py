"""``mtnav data build|check|show``: build a dataset in the field's format, validate any dataset, draw a scene."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mtnav.errors import OptionError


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
    b.add_argument("--visibility", choices=("capsule", "sphere"), default="capsule",
                   help="when an object counts as visible (the success map): capsule (default) = the simulator's "
                        "rule, its box within 1.5 m of the agent's vertical axis and any sample point in the frame "
                        "with a clear ray; sphere = this project's earlier rule, a clear in-frame point within "
                        "1.5 m of the camera")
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
    c.add_argument("--max-problems", type=int, default=200,
                   help="print at most this many problems (0: none, only the count)")
    c.set_defaults(func=_check)

    g = dsub.add_parser("grids", help="measure our reachable grids (reconstructed, real, with walls) against a "
                                      "grid file of known reachable cells")
    g.add_argument("reachable", type=Path, help="reachable-positions JSON {scene: [[x, z], ...]} (known real cells, "
                                                "e.g. a lower bound of the grids)")
    g.add_argument("--alfworld", type=Path, default=None,
                   help="the alfworld wheel or folder (default: the cache, downloaded on first use)")
    g.add_argument("--no-download", action="store_true", help="never fetch the alfworld wheel")
    g.add_argument("--episodes", type=Path, default=None,
                   help="a folder of episode lists ({room}_val_22.pkl): their start cells count as known reachable")
    g.set_defaults(func=_grids)

    st = dsub.add_parser("stats", help="states and mean shortest paths per room type; how an episode list fits")
    st.add_argument("root", type=Path, help="dataset folder")
    st.add_argument("--episodes", type=Path, default=None,
                    help="a folder of episode lists made elsewhere ({room}_val_22.pkl, e.g. the released ones)")
    st.add_argument("--split", choices=("val", "test"), default="val", help="which lists of --episodes")
    st.add_argument("--per-room", type=int, default=250, help="entries read from each list (default 250)")
    st.set_defaults(func=_stats)

    s = dsub.add_parser("show", help="draw a scene top-down as a PNG")
    s.add_argument("root", type=Path, help="dataset folder")
    s.add_argument("scene", help="scene name, e.g. FloorPlan1")
    s.add_argument("--state", default=None, help="a state key x|z|rotation|horizon: draw its view and what it sees "
                        "(write --state=KEY when the key starts with '-')")
    s.add_argument("--out", type=Path, default=None, help="PNG path (default: <scene>[_<state>].png here)")
    s.add_argument("--no-compare", action="store_true",
                   help="draw only the scene's own grid (default: also mark where another grid of the scene differs)")
    s.set_defaults(func=_show)


def _build(args: argparse.Namespace) -> int:
    from mtnav.offline.build import BuildOptions, build_dataset
    from mtnav.offline.check import check_dataset

    opts = BuildOptions(
        source=args.source, scenes=args.scenes, seed=args.seed, reachable=args.reachable, grids=args.grids,
        visibility=args.visibility, alfworld=args.alfworld, free_cells=args.free_cells, download=not args.no_download, dense=args.dense,
        count=args.count, room_types=tuple(args.room_types) if args.room_types else None,
        episodes_per_scene=args.episodes_per_scene, workers=args.workers, weights=args.weights, detr=args.detr,
    )
    report = build_dataset(args.out, opts, progress=True)
    print(report.summary())
    errors = [p for p in check_dataset(args.out) if p.severity == "error"]
    if errors:  # a build never says it succeeded on a folder that `mtnav data check` rejects
        for p in errors[:10]:
            print(p, file=sys.stderr)
        print(f"{args.out}: the build finished, but `mtnav data check` finds {len(errors)} error(s) in the folder",
              file=sys.stderr)
        return 1
    return 0


def _check(args: argparse.Namespace) -> int:
    from mtnav.offline.check import check_dataset
    from mtnav.offline.grid_info import grid_sources, minority_lines, summarize_sources

    if args.max_problems < 0:
        raise OptionError(f"--max-problems must be >= 0, got {args.max_problems}")
    problems = check_dataset(args.root)
    for p in problems[: args.max_problems]:
        print(p)
    if len(problems) > args.max_problems:
        print(f"... and {len(problems) - args.max_problems} more")
    if args.root.is_dir():
        records = grid_sources(args.root)
        print(f"{args.root}: {summarize_sources(records)}")
        for line in minority_lines(records):
            print(line)
    errors = sum(p.severity == "error" for p in problems)
    if errors:
        print(f"{args.root}: {errors} error(s), {len(problems) - errors} warning(s)", file=sys.stderr)
        return 1
    print(f"{args.root}: OK" + (f" ({len(problems)} warning(s))" if problems else ""))
    return 0


def _grids(args: argparse.Namespace) -> int:
    from mtnav.world.grid_report import ithor_report, robothor_report
    from mtnav.world.grid_sources import ROBOTHOR_SET, read_grid_plan
    from mtnav.world.thor import load_reachable_json

    reference = load_reachable_json(args.reachable)
    report: dict = {}
    if any(n.startswith("FloorPlan") and n not in ROBOTHOR_SET for n in reference):
        plan = read_grid_plan("auto", alfworld=args.alfworld, download=not args.no_download)
        if plan.real is None:
            print(f"no real grids ({plan.real_note}): measuring the reconstruction only", file=sys.stderr)
        extra = _episode_cells(args.episodes) if args.episodes else None
        report.update(ithor_report(reference, plan.real, extra))
    if any(n in ROBOTHOR_SET for n in reference):
        for kind, rows in robothor_report(reference).items():
            report.setdefault(kind, {}).update(rows)
    print(f"{'grid':<16} {'room type':<12} {'scenes':>6} {'precision':>9} {'recall':>7} {'recall alf.':>11} "
          f"{'recall eps':>10} {'on wall':>7} {'mean path':>9} {'median cells ours/file':>23}")
    for kind, rows in report.items():
        for room, r in rows.items():
            opt = lambda k, f: (f"{r[k]:{f}}" if k in r else "-")
            print(f"{kind:<16} {room:<12} {r['n_scenes']:>6} {r['precision']:>9.3f} {r['recall']:>7.3f} "
                  f"{opt('recall_alfworld', '.3f'):>11} {opt('recall_extra', '.3f'):>10} {opt('on_wall', 'd'):>7} "
                  f"{opt('mean_path', '.2f'):>9} {r['median_pred']:>11.0f} / {r['median_truth']:<9.0f}")
    print(json.dumps(report, sort_keys=True))
    return 0


def _episode_cells(folder: Path) -> dict[str, set]:
    """Start cells (lattice) of every episode list in a folder, by scene."""
    from mtnav.constants import GRID_SIZE
    from mtnav.offline.episodes import read_episodes
    from mtnav.offline.keys import parse_key

    out: dict[str, set] = {}
    for path in sorted(folder.glob("*_22.pkl")):
        for e in read_episodes(path):
            x, z, _, _ = parse_key(e.state)
            out.setdefault(e.scene, set()).add((round(x / GRID_SIZE), round(z / GRID_SIZE)))
    return out


def _stats(args: argparse.Namespace) -> int:
    from mtnav.offline.reader import OfflineDataset
    from mtnav.offline.stats import episode_fit, world_stats

    ds = OfflineDataset(args.root)
    world = world_stats(ds)
    fit = episode_fit(ds, args.episodes, args.split, args.per_room) if args.episodes else {}
    print(f"{'room type':<12} {'scenes':>6} {'states':>8} {'visible':>8} {'mean path':>9}" +
          (f" | {'listed':>6} {'on grid':>7} {'snapped':>7} {'skipped':>7} {'mean path':>9}" if fit else ""))
    for room, w in world.items():
        line = f"{room:<12} {w['scenes']:>6} {w['states']:>8} {w['visible']:>8} {w['mean_path']:>9.2f}"
        if room in fit:
            f = fit[room]
            line += (f" | {f['listed']:>6} {f['on_grid']:>7} {f['snapped']:>7} {f['skipped']:>7} "
                     f"{f['mean_path']:>9.2f}")
        print(line)
    print(json.dumps({"world": world, "episodes": fit}, sort_keys=True))
    return 0


def _show(args: argparse.Namespace) -> int:
    from mtnav.viz.scene_map import show_scene

    out = show_scene(args.root, args.scene, state=args.state, out=args.out, compare=not args.no_compare)
    print(out)
    return 0
