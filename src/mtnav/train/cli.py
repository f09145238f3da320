"""``mtnav train PRESET [--run-dir DIR] [--resume] [--procs N] [key=value ...]``."""

from __future__ import annotations

import argparse
import json
import os

from mtnav.config.train_presets import train_preset_names  # torch-free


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

    c = sub.add_parser("config", help="show a run's whole configuration (train, task, model) before training it",
                       description="Print the nested configuration `mtnav train PRESET key=value ...` would train "
                                   "(or a run folder's own) as YAML: every option by its path; any leaf may be set "
                                   "as path=value, or by its name alone where that is unique.")
    show = c.add_subparsers(dest="config_command", metavar="ACTION", required=True).add_parser(
        "show", help="print the configuration as YAML")
    show.add_argument("preset", metavar="PRESET|RUN_DIR",
                      help=f"training preset ({', '.join(train_preset_names())}), a model preset, or a run folder")
    show.add_argument("overrides", nargs="*", metavar="key=value", help="options, as for `mtnav train`")
    show.set_defaults(func=run_show)


def run(args: argparse.Namespace) -> int:
    from mtnav.config.run import run_config
    from mtnav.config.train import TrainConfigError
    from mtnav.train.launch import launch_ranks, tie_rank_to_launcher
    from mtnav.train.run import train

    tie_rank_to_launcher()  # a rank of --procs N (or of any torchrun): no orphan when the launcher is killed
    run_cfg = run_config(args.preset, args.overrides)  # parsed once, validated once
    cfg = run_cfg.train
    if args.procs < 1:
        raise TrainConfigError(f"--procs must be >= 1, got {args.procs}")
    if args.procs > 1 and "WORLD_SIZE" not in os.environ:
        if cfg.trainer == "a3c":
            raise TrainConfigError("--procs is for the batched trainers (a2c, ppo); trainer=a3c has its own "
                                   "worker processes (workers=N)")
        return launch_ranks(args.procs, args.preset, args.overrides, args.run_dir, args.resume)
    # on --resume, an option that differs from the run's is refused unless a resumed run may change it
    result = train(cfg, args.run_dir, resume=args.resume, changed=run_cfg.changed_values())
    if int(os.environ.get("RANK", "0")) != 0:  # under torchrun rank 0 alone validates, writes and reports
        return 0
    val = result.get("val") or {}
    print(f"trained {result['steps']} steps, {result['episodes']} episodes in {result['seconds']:.0f} s"
          f"{compile_note(result)}; val SR {100 * (val.get('success') or 0):.1f} SPL "
          f"{100 * (val.get('spl') or 0):.1f}; checkpoint {result['checkpoint']}")
    keys = ("steps", "episodes", "seconds", "compile_s", "checkpoint", "run_dir")
    print(json.dumps({k: result[k] for k in keys if k in result}))
    return 0


def run_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mtnav.config.train import read_config, show_config, with_items
    from mtnav.config.train_presets import train_config

    from mtnav.errors import MissingFileError
    from mtnav.config.train_presets import is_preset

    folder = Path(args.preset)
    if (folder / "config.yaml").is_file():
        cfg = with_items(read_config(folder / "config.yaml"), args.overrides)
    elif folder.is_dir():
        raise MissingFileError(f"{folder}: a folder without a config.yaml, so not a run folder (a run folder is "
                               "what `mtnav train --run-dir` writes)")
    elif not is_preset(args.preset):
        raise MissingFileError(f"{folder}: no such run folder, nor a preset (training presets "
                               f"{', '.join(train_preset_names())}, or a model preset: mtnav model summary)")
    else:
        cfg = train_config(args.preset, args.overrides)
    print(show_config(cfg).rstrip())
    return 0


def compile_note(result: dict) -> str:
    """`` (of which N s compiling the policy step)`` where the run compiled one, else nothing: a first run on a new
    machine spends minutes there, which is not the trainer's speed."""
    seconds = result.get("compile_s") or 0.0
    return f" (of which {seconds:.0f} s compiling the policy step)" if seconds else ""
