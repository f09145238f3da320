"""``mtnav train PRESET [--run-dir DIR] [--resume] [key=value ...]``."""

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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mtnav.train.config import split_overrides, train_config
    from mtnav.train.run import train

    cfg = train_config(args.preset, args.overrides)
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
