"""The notices the library logs (``mtnav.*`` loggers), captured for a test: what the command line prints on stderr."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def captured_log(level: int = logging.INFO) -> Iterator[list[str]]:
    """The messages logged under ``mtnav`` while the block runs, as a list that fills as they come."""
    lines: list[str] = []
    handler = logging.Handler(level)
    handler.emit = lambda record: lines.append(record.getMessage())  # type: ignore[method-assign]
    logger = logging.getLogger("mtnav")
    before = logger.level
    logger.addHandler(handler)
    logger.setLevel(level)
    try:
        yield lines
    finally:
        logger.removeHandler(handler)
        logger.setLevel(before)


__all__ = ["captured_log"]
