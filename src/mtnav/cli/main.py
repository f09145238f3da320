"""The ``mtnav`` console script: thin argparse commands over the library.

Each command group lives in its own module with a ``register(subparsers)`` function, so adding a command never
touches the others. Errors the user can fix (bad paths, malformed files, unknown options) print one line naming
the file, key or option and exit with status 2 instead of a traceback (set MTNAV_DEBUG=1 to see it).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

# Modules that add commands; each has register(subparsers). Missing optional ones are skipped quietly.
COMMAND_MODULES: tuple[str, ...] = (
    "mtnav.cli.data",
    "mtnav.evaluation.cli",
    "mtnav.models.cli",
    "mtnav.cli.bench",
    "mtnav.cli.quickstart",
    "mtnav.train.cli",
    "mtnav.viz.cli",
    "mtnav.experiments.cli",
    "mtnav.report.cli",
)


class UserError(Exception):
    """An error caused by the user's input; printed as one line, exit status 2."""


# The commands' key=value lists. argparse fills a positional list only before the first flag, so items given
# after one (``train quick --run-dir R total_steps=N``) arrive as unrecognised; they are appended here instead.
KEY_VALUE_ARGS: tuple[str, ...] = ("overrides", "options")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mtnav",
        description="Meta-ability decoupling and the multiple-thinking agent for object navigation.",
    )
    parser.add_argument("--version", action="version", version=f"mtnav {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and name.startswith(e.name):
                continue  # that command group is not part of this install
            raise
        module.register(sub)
    return parser


def _version() -> str:
    from mtnav import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        target = next((n for n in KEY_VALUE_ARGS if isinstance(getattr(args, n, None), list)), None)
        stray = [e for e in extra if target is None or e.startswith("-") or "=" not in e]
        if stray:
            parser.error(f"unrecognized arguments: {' '.join(stray)}")
        getattr(args, target).extend(extra)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print("mtnav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        sys.stdout = open(os.devnull, "w")
        return 0
    except (UserError, FileNotFoundError, FileExistsError, NotADirectoryError, ValueError, KeyError,
            PermissionError, IsADirectoryError) as e:
        if os.environ.get("MTNAV_DEBUG"):
            raise
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"mtnav {args.command}: error: {msg}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
