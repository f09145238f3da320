"""``mtnav eval``: run an agent on a split's episode lists, write the results JSON and print a table."""

from __future__ import annotations

import argparse

from mtnav.errors import OptionError
from mtnav.evaluation.results import format_table
from mtnav.evaluation.runner import DEFAULT_NUM_ENVS, evaluate
from mtnav.offline.episodes import EPISODE_SPLITS
from mtnav.config.options import check_seed, unique_keys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="evaluate an agent (random, oracle or a checkpoint) on val or test episodes",
                       description="Evaluate an agent on a dataset's episode lists; prints SR, SPL, SSR, NSNPL, "
                                   "REP, CP for ALL and L>=5 and writes the results JSON.")
    p.add_argument("--agent", required=True, metavar="random|oracle|PATH",
                   help="'random', 'oracle' (shortest paths, privileged) or a model checkpoint file")
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--split", required=True, choices=EPISODE_SPLITS, help="which episode lists")
    p.add_argument("--episodes", type=int, default=None, metavar="N",
                   help="the first N episodes of each room type (default: all; the field uses 250)")
    p.add_argument("--out", default=None, metavar="FILE", help="results JSON to write")
    p.add_argument("--sample", action="store_true",
                   help="draw a checkpoint's actions from its policy (seeded by --seed) instead of taking its "
                        "argmax, as the field does; by argmax an agent facing a wall sees the same observation "
                        "at every bump and can repeat MoveAhead to the end of the episode")
    p.add_argument("--lists", default=None, metavar="DIR",
                   help="run the field's released episode lists in DIR ({room}_{split}_22.pkl, as SAVN/HOZ/DOA/MT "
                        "ship them) instead of the dataset's own: goals resolve to the dataset's instances of their "
                        "type, starts snap to its grid, and what cannot run here is skipped and counted")
    p.add_argument("--seed", type=int, default=0, help="seed of the agent (random) and the env")
    p.add_argument("--num-envs", type=int, default=DEFAULT_NUM_ENVS, help="episodes run side by side")
    p.add_argument("--record", action="store_true",
                   help="keep every step (states, actions, detections, per-thinking activations) in the results, "
                        "for `mtnav viz summary`")
    p.add_argument("--threads", type=int, default=0, metavar="N",
                   help="torch threads for a checkpoint's forward passes (default 0: the cores other processes "
                        "leave free)")
    p.add_argument("--task", action="append", default=[], metavar="KEY=VALUE",
                   help="evaluation task option, repeatable: any option of a run's `task` section (`mtnav config "
                        "show`), by path or name: collisions=move_ahead|any (what CP counts), seen_threshold=C (the "
                        "'navigate to' phase), the memories history_capacity=N, obstacle_capacity=N, "
                        "tomg_threshold=C (default: the checkpoint's), max_steps_eval=N, ...")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.num_envs < 1:
        raise OptionError(f"--num-envs must be >= 1, got {args.num_envs}")
    check_seed(args.seed, "--seed")
    if args.threads < 0:
        raise OptionError(f"--threads must be >= 0, got {args.threads}")
    unique_keys(args.task, "--task option")
    if args.agent not in ("random", "oracle"):  # a checkpoint: torch's threads matter
        import torch

        from mtnav.cores import free_cores

        torch.set_num_threads(args.threads or free_cores())
    results = evaluate(args.data, agent=args.agent, split=args.split, episodes=args.episodes, out=args.out,
                       seed=args.seed, num_envs=args.num_envs, record=args.record,
                       task=args.task, lists=args.lists, sample=args.sample)
    print(f"{results['agent']} on {results['split']}: {results['evaluated']} episodes "
          f"in {results['wall_time_s']:.1f} s")
    print(format_table(results))
    if args.out:
        print(f"results: {args.out}")
    return 0
