"""Errors and problem reports of the offline format.

Every reader either raises one ``DatasetError`` (normal use: the CLI prints it as one line) or, when handed a
``ProblemLog``, records every problem and carries on (``mtnav data check``), so the same parsing code serves both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mtnav.errors import DataError


class DatasetError(DataError):
    """A dataset file is missing or wrong; ``path`` is the file, ``key`` the entry within it ('' for the file)."""

    def __init__(self, path: str | Path, key: str, message: str) -> None:
        self.path = str(path)
        self.key = key
        self.message = message
        where = f"{self.path} [{key}]" if key else self.path
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Problem:
    """One problem found by ``check``: the file, the key inside it ('' for the whole file), what is wrong."""

    file: str
    key: str
    message: str
    severity: str = "error"  # "error" or "warning" (e.g. an episode start that must be snapped)

    def __str__(self) -> str:
        where = f"{self.file} [{self.key}]" if self.key else self.file
        return f"{self.severity}: {where}: {self.message}"


@dataclass
class ProblemLog:
    """Collects problems instead of raising, so a checker can report all of them."""

    problems: list[Problem] = field(default_factory=list)

    def add(self, path: str | Path, key: str, message: str, severity: str = "error") -> None:
        self.problems.append(Problem(str(path), key, message, severity))


def report(log: ProblemLog | None, path: str | Path, key: str, message: str) -> None:
    """Raise a ``DatasetError``, or record it when a ``ProblemLog`` is given (the caller then skips the entry)."""
    if log is None:
        raise DatasetError(path, key, message)
    log.add(path, key, message)


__all__ = ["DatasetError", "Problem", "ProblemLog", "report"]
