"""``mtnav report PRESET``: train (or reuse) and evaluate every experiment of a report preset, write the report."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="the paper's tables and figures: train/reuse, evaluate, write a Markdown report",
                       description="Runs every (experiment, seed) of a report preset that is not done yet and "
                                   "writes OUT/report.md with its tables and figures (OUT/report.partial.md when "
                                   "something is missing; a complete report.md is never replaced by a partial one).")
    p.add_argument("preset", metavar="PRESET", help="report preset: smoke, quick, paper (mtnav experiment list), or a .yaml file")
    p.add_argument("--out", default=None, metavar="DIR", help="report folder (default: reports/PRESET)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="runs side by side, each with its share of the cores (default: the preset's)")
    p.add_argument("--no-train", action="store_true",
                   help="only reuse finished runs under OUT/runs; a missing one is an error")
    p.add_argument("--only", nargs="+", default=None, metavar="EXPERIMENT",
                   help="run only these experiments (the report is then partial)")
    p.add_argument("--embeddings", default=None, metavar="GLOVE|minilm",
                   help="class embeddings for the zero-shot experiments (a GloVe .txt/.hdf5 file, or minilm); "
                        "without them Tables 4 and 9 are left out")
    p.add_argument("--free-cells", default=None, metavar="FILE",
                   help="JSON {scene: [[x, z], ...]} of RoboTHOR cells known to be free (e.g. your RoboTHOR "
                        "episodes' cells): its interior walls are rebuilt from them (as by mtnav data build "
                        "--free-cells), in the dataset folder's _walls twin; without it RoboTHOR has no interior walls")
    p.add_argument("--partial", action="store_true",
                   help="write the report from the runs that have finished (evaluating them if needed); train "
                        "nothing and list the rest as missing (a report built over several sittings)")
    p.add_argument("--plan", action="store_true",
                   help="print the compute plan (runs left, env steps, hours) and exit without training")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.plan:
        return _print_plan(args)
    from mtnav.report.build import make_report

    result = make_report(args.preset, args.out, jobs=args.jobs, allow_train=not args.no_train, only=args.only,
                         embeddings=args.embeddings, partial=args.partial, free_cells=args.free_cells)
    state = "complete" if result.complete else "PARTIAL"
    print(f"report {state}: {result.markdown} ({result.seconds / 60:.1f} min)")
    for f in result.failures:
        print(f"  failed: {f}")
    if result.missing:
        print(f"  missing: {', '.join(result.missing)}")
    return 0 if result.complete or args.only or args.partial else 1


def _print_plan(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mtnav.experiments.plan import plan, plan_text
    from mtnav.experiments.spec import load_budget

    budget = load_budget(args.preset)
    out = Path(args.out) if args.out else Path("reports") / budget.name
    print(plan_text(budget, plan(budget, out, args.only), args.jobs or budget.jobs))
    return 0
