"""``mtnav model ...`` commands: ``summary PRESET [key=value ...]``."""

from __future__ import annotations

import argparse

from mtnav.config.model_presets import preset_names  # torch-free


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("model", help="inspect models: presets, parts, parameter counts")
    model_sub = p.add_subparsers(dest="model_command", metavar="SUBCOMMAND")
    s = model_sub.add_parser(
        "summary",
        help="print a preset's thinkings, the parameters of each part and one forward pass; last line JSON",
    )
    s.add_argument("preset", help=f"one of: {', '.join(preset_names())}")
    s.add_argument("overrides", nargs="*", metavar="key=value", help="model options, e.g. size=small mtc=false")
    s.set_defaults(func=_summary)
    p.set_defaults(func=lambda args: p.print_help() or 1)


def _summary(args: argparse.Namespace) -> int:
    from mtnav.models.summary import model_summary

    model_summary(args.preset, args.overrides)
    return 0
