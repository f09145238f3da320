"""The ``mtnav`` console script: thin argparse commands over the library.

Each command group lives in its own module with a ``register(subparsers)`` function, so adding a command never
touches the others. Errors the user can fix (:class:`~mtnav.errors.MtnavError`: bad options, missing or malformed
files, datasets or runs that do not fit) print one line naming the file, key or option and exit with status 2
instead of a traceback (set MTNAV_DEBUG=1 to see it), as does the operating system refusing a path (an ``OSError``
that names a file: permission denied) and a full disk, wherever it is met (the writers name the file:
:class:`~mtnav.errors.DiskFullError`). Any other exception is a bug and keeps its traceback.
The library reports progress through :mod:`logging` (``mtnav.*`` loggers); :func:`configure_logging` shows those
records on stderr, one plain line each.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import threading
from collections.abc import Sequence

from mtnav.errors import MtnavError
from mtnav.fileio import is_disk_full
from mtnav.config.options import unique_keys

# Modules that add commands; each has register(subparsers). Missing optional ones are skipped quietly.
COMMAND_MODULES: tuple[str, ...] = (
    "mtnav.cli.data",
    "mtnav.evaluation.cli",
    "mtnav.models.cli",
    "mtnav.bench.cli",
    "mtnav.cli.quickstart",
    "mtnav.train.cli",
    "mtnav.viz.cli",
    "mtnav.experiments.cli",
    "mtnav.report.cli",
)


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


class _StderrHandler(logging.StreamHandler):
    """Writes each record to the ``sys.stderr`` of the moment (a test or a pipe may have replaced it)."""

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def configure_logging() -> None:
    """Show the library's log records (``mtnav.*``: progress of builds, reports, waits) as plain lines on stderr;
    MTNAV_DEBUG=1 adds the debug records. Idempotent."""
    logger = logging.getLogger("mtnav")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
        logger.propagate = False
    logger.setLevel(logging.DEBUG if os.environ.get("MTNAV_DEBUG") else logging.INFO)


def quiet_full_disk_in_threads() -> None:
    """A writer thread that meets a full disk (TensorBoard's) keeps its traceback to itself: the main thread meets
    the same error when it next writes and reports it as one line. Idempotent; MTNAV_DEBUG=1 shows it."""
    previous = threading.excepthook
    if getattr(previous, "mtnav_quiet", False):
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        if args.exc_value is None or not is_disk_full(args.exc_value) or os.environ.get("MTNAV_DEBUG"):
            previous(args)

    hook.mtnav_quiet = True  # type: ignore[attr-defined]
    threading.excepthook = hook


def main(argv: Sequence[str] | None = None) -> int:
    configure_logging()
    quiet_full_disk_in_threads()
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
        for name in KEY_VALUE_ARGS:
            if isinstance(getattr(args, name, None), list):
                unique_keys(getattr(args, name))
        result = args.func(args)
    except KeyboardInterrupt:
        print("mtnav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        sys.stdout = open(os.devnull, "w")
        return 0
    except (MtnavError, OSError) as e:
        if os.environ.get("MTNAV_DEBUG") or not user_error(e):
            raise
        close_progress_bars()
        print(f"mtnav {args.command}: error: {error_line(e)}", file=sys.stderr)
        return 2
    return int(result or 0)


def close_progress_bars() -> None:
    """Close the progress bars a failed command left open (a build's, a training's), so that its error starts a
    line of its own instead of trailing the bar."""
    tqdm = sys.modules.get("tqdm")
    for bar in list(getattr(getattr(tqdm, "tqdm", None), "_instances", ())):
        bar.close()


def user_error(e: BaseException) -> bool:
    """An error to report as one line: ours for the user, the system refusing a path that it names, a full disk."""
    return isinstance(e, MtnavError) or (isinstance(e, OSError) and (e.filename is not None or is_disk_full(e)))


def error_line(e: BaseException) -> str:
    """The message of a :func:`user_error`, on one line (HDF5 spreads a full disk over several)."""
    if isinstance(e, KeyError) and e.args:
        return str(e.args[0])
    if is_disk_full(e) and not isinstance(e, MtnavError):  # met by a writer that does not name its file
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        return f"{where}cannot write, the disk is full (no space left on device): {' '.join(str(e).split())[:300]}"
    return str(e)


if __name__ == "__main__":
    sys.exit(main())
