"""The console script: user errors (MtnavError) are one line and exit 2, any other exception keeps its traceback;
the library's log records are shown as plain lines on stderr."""

from __future__ import annotations

import argparse
import logging

import pytest

from mtnav.cli import main as cli
from mtnav.errors import (
    AlreadyExistsError, BadFileError, CheckpointError, DataError, MissingFileError, MtnavError, NotAFolderError,
    OptionError, UnknownNameError,
)
from mtnav.experiments.spec import ExperimentError
from mtnav.config.model import ConfigError
from mtnav.offline.errors import DatasetError
from mtnav.config.train import TrainConfigError


def _run_raising(monkeypatch, exc: BaseException) -> int:
    parser = argparse.ArgumentParser()
    parser.set_defaults(func=lambda args: (_ for _ in ()).throw(exc), command="probe")
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    return cli.main([])


@pytest.mark.parametrize("exc", [OptionError("--seed must be >= 0, got -1"), MissingFileError("x.pt: not found"),
                                 UnknownNameError("unknown scene 'FloorPlan9'"),
                                 PermissionError(13, "Permission denied", "/root/out")])
def test_user_errors_are_one_line(monkeypatch, capsys, exc) -> None:
    assert _run_raising(monkeypatch, exc) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mtnav probe: error: ")
    assert "\"'" not in err[0] and "Traceback" not in err[0]  # a KeyError's message, not its repr


@pytest.mark.parametrize("exc", [ValueError("a bug"), KeyError("a bug"), OSError("no file named")])
def test_other_exceptions_keep_their_traceback(monkeypatch, exc) -> None:
    with pytest.raises(type(exc), match="bug|no file"):
        _run_raising(monkeypatch, exc)


def test_user_error_classes_keep_their_builtin_bases() -> None:
    for cls, builtin in ((OptionError, ValueError), (MissingFileError, FileNotFoundError), (BadFileError, ValueError),
                         (NotAFolderError, NotADirectoryError), (AlreadyExistsError, FileExistsError),
                         (CheckpointError, ValueError), (DataError, ValueError), (UnknownNameError, KeyError),
                         (ConfigError, ValueError), (TrainConfigError, ValueError), (DatasetError, ValueError),
                         (ExperimentError, ValueError)):
        assert issubclass(cls, MtnavError) and issubclass(cls, builtin), cls


def test_library_log_records_are_plain_lines_on_stderr(capsys) -> None:
    cli.configure_logging()
    cli.configure_logging()  # idempotent: one handler
    logging.getLogger("mtnav.report.build").info("report smoke: 24 (experiment, seed) jobs, 0 to run")
    logging.getLogger("mtnav.fileio").debug("not shown without MTNAV_DEBUG")
    assert capsys.readouterr().err == "report smoke: 24 (experiment, seed) jobs, 0 to run\n"
