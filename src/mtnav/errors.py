"""The errors a user can fix, under one base class that the command line reports as one line.

Raise an :class:`MtnavError` subclass for what the user caused and can correct — a bad option, a missing or
malformed file, a dataset, checkpoint or run folder that does not fit — with a message that names the option,
file or key. ``mtnav`` prints such an error as ``mtnav COMMAND: error: MESSAGE`` and exits with status 2; any other
exception is a bug and keeps its traceback. Each class also derives from the builtin it stands for (``ValueError``,
``FileNotFoundError``, ...), so code that catches the builtin keeps working.
"""

from __future__ import annotations

import errno


class MtnavError(Exception):
    """A user error: the message says what is wrong and names the option, file or key."""


class OptionError(MtnavError, ValueError):
    """A bad command-line flag or ``key=value`` option, or a bad value given with one (a scene name, a state key)."""


class DataError(MtnavError, ValueError):
    """The data cannot serve what was asked (no usable scene, no episode of the asked kind); the message says which.

    :class:`~mtnav.offline.errors.DatasetError` is the kind that names a dataset file and key.
    """


class MissingFileError(MtnavError, FileNotFoundError):
    """A file or folder the user named (or that a dataset or run should hold) is not there."""


class BadFileError(MtnavError, ValueError):
    """A file the user gave cannot be read as what it should be (not JSON, not a weights file, ...)."""


class UnknownNameError(MtnavError, KeyError):
    """A name the user gave (a scene, an episode, a target class) is not among those the data has."""

    def __str__(self) -> str:  # the message as written, not KeyError's repr of it
        return str(self.args[0]) if self.args else ""


class NotAFolderError(MtnavError, NotADirectoryError):
    """A path the user gave as a folder is a file."""


class AlreadyExistsError(MtnavError, FileExistsError):
    """A path that must be new (a new run folder) already holds something."""


class InUseError(MtnavError, BlockingIOError):
    """A folder that takes one writer at a time (a run folder) is held by another live process; the message names
    its pid."""


class CheckpointError(MtnavError, ValueError):
    """A checkpoint file is missing, unreadable, unsafe, damaged or does not fit; the message names the file."""


class DiskFullError(MtnavError, OSError):
    """A write failed because the disk (or the user's quota) is full; the message names the file or folder.

    Its ``errno`` is ``ENOSPC``, so code that checks an ``OSError``'s errno still sees a full disk; ``path`` is the
    file or folder that could not be written.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(message)
        self.errno = errno.ENOSPC
        self.path = path


__all__ = ["AlreadyExistsError", "BadFileError", "CheckpointError", "DataError", "DiskFullError", "InUseError",
           "MissingFileError", "MtnavError", "NotAFolderError", "OptionError", "UnknownNameError"]
