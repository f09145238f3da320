"""``mtnav train PRESET [--run-dir DIR] [--resume] [--procs N] [key=value ...]``."""

from __future__ import annotations

import argparse
import json
import os

from mtnav.train.config import train_preset_names  # torch-free


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a model (presets: paper, quick, or any model preset)",
                       description="Train a preset; key=value sets training options (trainer, num_envs, lr, "
                                   "total_steps, ...) and model options (lstm_hidden, mtc, ...). Output: "
                                   "runs/<name>/<time>/{checkpoints,tb,metrics,config.yaml}. Under torchrun it "
                                   "trains with DistributedDataParallel.")
    p.add_argument("preset", help=f"training preset ({', '.join(train_preset_names())}) or a model preset")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="training or model options")
    p.add_argument("--run-dir", default=None, metavar="DIR", help="the run folder (default: runs/<name>/<time>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --run-dir (default: the newest run of this name) from its last checkpoint")
    p.add_argument("--procs", type=int, default=1, metavar="N",
                   help="train as N ranks on this machine (torchrun --standalone), one thread each unless threads= "
                        "is given: on a CPU two one-thread ranks train faster than one two-thread process (on 2 "
                        "cores 1.2x for quick, 1.3x for paper); an update then averages N x num_envs environments, "
                        "so a run makes 1/N of the updates per env step and learns less per step before its "
                        "plateau (default: 1)")
    p.set_defaults(func=run)


def launch_ranks(args: argparse.Namespace) -> int:
    """``mtnav train`` again under ``torch.distributed.run`` with ``args.procs`` ranks on this machine."""
    import subprocess
    import sys

    overrides = list(args.overrides)
    if not any(o.startswith("threads=") for o in overrides):
        overrides.append("threads=1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={args.procs}",
           "-m", "mtnav.cli.main", "train", args.preset, *overrides]
    cmd += ["--run-dir", str(args.run_dir)] if args.run_dir else []
    cmd += ["--resume"] if args.resume else []
    return subprocess.run(cmd, env={**os.environ, "OMP_NUM_THREADS": "1"}, check=False).returncode


def run(args: argparse.Namespace) -> int:
    from mtnav.train.config import TrainConfigError, split_overrides, train_config
    from mtnav.train.run import train

    cfg = train_config(args.preset, args.overrides)
    if args.procs < 1:
        raise TrainConfigError(f"--procs must be >= 1, got {args.procs}")
    if args.procs > 1 and "WORLD_SIZE" not in os.environ:
        if cfg.trainer == "a3c":
            raise TrainConfigError("--procs is for the batched trainers (a2c, ppo); trainer=a3c has its own "
                                   "worker processes (workers=N)")
        return launch_ranks(args)
    changed, model_changes = split_overrides(args.overrides)
    if model_changes:  # on --resume, a model option that differs from the run's is refused
        changed["model_overrides"] = cfg.model_overrides
    result = train(cfg, args.run_dir, resume=args.resume, changed=changed)
    if int(os.environ.get("RANK", "0")) != 0:  # under torchrun rank 0 alone validates, writes and reports
        return 0
    val = result.get("val") or {}
    print(f"trained {result['steps']} steps, {result['episodes']} episodes in {result['seconds']:.0f} s; "
          f"val SR {100 * (val.get('success') or 0):.1f} SPL {100 * (val.get('spl') or 0):.1f}; "
          f"checkpoint {result['checkpoint']}")
    print(json.dumps({k: result[k] for k in ("steps", "episodes", "seconds", "checkpoint", "run_dir")}))
    return 0
