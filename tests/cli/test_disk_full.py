"""A full disk is a one-line error, and the last good checkpoint and data are left as they were.

The full disk is injected: the writer's own write (``torch.save``, an ``os.write`` of a log, TensorBoard's record
writer, an HDF5 dataset, a file's bytes) writes part of its data, as a real one does, then raises ``ENOSPC``.
Each test runs the command as a user would (``mtnav.cli.main``) and checks its one line, its exit status and
that every file written before is byte-identical afterwards, with no temporary file left behind.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import h5py
import pytest
import torch

import mtnav.fileio as fileio
from mtnav.cli.main import main
from mtnav.errors import DiskFullError
from mtnav.fileio import TEMP_RE, append_text, atomic_write_text, is_disk_full
from mtnav.offline.manifest import read_manifest
from mtnav.testing.datasets import TEST_SCENES
from mtnav.config.train_presets import train_config
from mtnav.train.run import train

pytestmark = pytest.mark.data

TINY = ["num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1",
        "lstm_hidden=32", "fusion_channels=4"]
# what h5py raises when HDF5's write hits a full disk (the text HDF5 gives, errno 28)
HDF5_FULL = ("Can't synchronously write data (file write failed: time = Mon Jan  1 00:00:00 2026\n, filename = "
             "'x.h5', file descriptor = 5, errno = 28, error message = 'No space left on device', buf = 0x0, "
             "total write size = 4096, bytes this sub-write = 4096, offset = 0)")


def enospc() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def no_space(*args, **kwargs):
    """A writer that finds the disk full before it writes anything."""
    raise enospc()


def snapshot(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    """Every file under ``folder`` (but ``skip``) and its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name not in skip}


def temps(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if TEMP_RE.match(p.name)]


def error_lines(err: str) -> list[str]:
    """The command's error lines; a traceback (or an ignored exception) anywhere fails the test."""
    assert "Traceback" not in err and "Exception ignored" not in err and "Exception in thread" not in err, err
    return [line for line in err.splitlines() if "error" in line.lower()]


# ------------------------------------------------------------------------------------------ the writers
def test_an_atomic_write_on_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "report.md"
    path.write_text("the old report\n")

    def half_then_full(self, data):
        with open(self, "wb") as f:
            f.write(bytes(data)[: len(data) // 2])
        raise enospc()

    monkeypatch.setattr(Path, "write_bytes", half_then_full)
    with pytest.raises(DiskFullError, match=rf"^{path}: cannot write, the disk is full") as info:
        atomic_write_text(path, "a new report that does not fit\n")
    assert info.value.errno == errno.ENOSPC and info.value.path == str(path)
    assert path.read_text() == "the old report\n" and temps(tmp_path) == []


def test_a_log_line_is_appended_whole_or_not_at_all(tmp_path, monkeypatch):
    path = tmp_path / "train.jsonl"
    path.write_text('{"step": 1}\n')
    real_write = os.write

    def part_then_full(fd, data):
        real_write(fd, bytes(data[:5]))  # half a line reaches the disk, then it is full
        raise enospc()

    monkeypatch.setattr(fileio.os, "write", part_then_full)
    with pytest.raises(DiskFullError, match=rf"^{path}: cannot write, the disk is full"):
        append_text(path, '{"step": 2}\n')
    with pytest.raises(DiskFullError):
        append_text(tmp_path / "new.jsonl", '{"step": 2}\n')
    monkeypatch.undo()
    assert path.read_text() == '{"step": 1}\n' and not (tmp_path / "new.jsonl").exists()
    append_text(path, '{"step": 2}\n')
    assert path.read_text() == '{"step": 1}\n{"step": 2}\n'


def test_what_counts_as_a_full_disk():
    assert is_disk_full(enospc()) and is_disk_full(OSError(errno.EDQUOT, "Disk quota exceeded"))
    assert is_disk_full(OSError(errno.ENOSPC, HDF5_FULL))
    try:  # torch's zip writer raises this over the ENOSPC of the write it was closing
        try:
            raise enospc()
        except OSError:
            raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 576 vs 534")
    except RuntimeError as e:
        assert is_disk_full(e)
    assert not is_disk_full(OSError(errno.EACCES, "Permission denied"))
    assert not is_disk_full(RuntimeError("unexpected pos 576 vs 534")) and not is_disk_full(ValueError("x"))


# ------------------------------------------------------------------------------------------ the command line
def test_a_full_disk_that_no_writer_named_is_still_one_line(test_dataset, monkeypatch, capsys):
    """HDF5's errno 28 spreads over two lines and names no file in ``filename``: still one line, status 2."""
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, HDF5_FULL)

    monkeypatch.setattr("mtnav.train.run.train", full)
    code = main(["train", "quick", f"data={test_dataset}", *TINY])
    err = capsys.readouterr().err
    assert code == 2 and error_lines(err) == err.splitlines(), err
    (line,) = err.splitlines()
    assert line.startswith("mtnav train: error: cannot write, the disk is full (no space left on device): ")
    assert "filename = 'x.h5'" in line


def test_a_writer_threads_full_disk_is_left_to_the_main_thread(monkeypatch):
    """TensorBoard's thread meets the full disk first; its traceback would come before the one line."""
    import threading

    from mtnav.cli.main import quiet_full_disk_in_threads

    seen = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(type(args.exc_value)))
    quiet_full_disk_in_threads()
    quiet_full_disk_in_threads()  # once only
    for error in (enospc(), ValueError("a bug")):
        def fail(error=error):
            raise error
        t = threading.Thread(target=fail)
        t.start()
        t.join()
    assert seen == [ValueError]  # a bug in a thread still shows


# ------------------------------------------------------------------------------------------ training
@pytest.fixture(scope="module")
def stopped_run(test_dataset, tmp_path_factory) -> Path:
    """A run stopped at step 160 with checkpoints at 80 and 160, to be resumed onto a full disk."""
    run = tmp_path_factory.mktemp("disk-full") / "run"
    train(train_config("quick", [f"data={test_dataset}", *TINY, "total_steps=160", "ckpt_interval=80",
                                 "keep_last=10"]), run)
    return run


def resume(run: Path, data: Path, capsys) -> tuple[int, list[str]]:
    capsys.readouterr()
    code = main(["train", "quick", f"data={data}", *TINY, "--run-dir", str(run), "--resume", "total_steps=320"])
    return code, error_lines(capsys.readouterr().err)


def check_kept(run: Path, before: dict[str, bytes], code: int, lines: list[str], names: str, data: Path,
               capsys, grown: tuple[str, ...] = ()) -> None:
    """One line naming what could not be written and the intact checkpoint; every file as it was (the logs in
    ``grown`` may have gained whole lines; the attempt's new TensorBoard event file aside); resumable."""
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith("mtnav train: error: ") and names in lines[0], lines[0]
    assert "the disk is full" in lines[0]
    assert f"the last good checkpoint, {run / 'checkpoints' / 'ckpt-000000000160.pt'}, is intact" in lines[0]
    after = snapshot(run, skip=("config.yaml",))
    assert {k for k in after if k not in before and not k.startswith("tb/")} == set()
    for name, data_before in before.items():
        if name in grown:
            assert after[name].startswith(data_before) and after[name].endswith(b"\n"), name
        else:
            assert after[name] == data_before, name
    assert temps(run) == []
    code, lines = resume(run, data, capsys)  # with space again, the run goes on from the kept checkpoint
    assert code == 0 and lines == [] and (run / "checkpoints" / "ckpt-000000000320.pt").is_file()


def test_a_checkpoint_that_does_not_fit_keeps_the_last_good_one(stopped_run, test_dataset, tmp_path, monkeypatch,
                                                               capsys):
    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    before = snapshot(run, skip=("config.yaml",))  # config.yaml is rewritten by every resume (allowed changes)

    def full_disk_save(obj, f, *args, **kwargs):
        f.write(b"PK\x03\x04" + bytes(4096))  # the zip's first bytes reach the disk, then it is full
        raise enospc()

    monkeypatch.setattr(torch, "save", full_disk_save)
    code, lines = resume(run, test_dataset, capsys)
    monkeypatch.undo()
    check_kept(run, before, code, lines, f"{run / 'checkpoints' / 'ckpt-000000000240.pt'}: cannot write",
               test_dataset, capsys, grown=("metrics/train.jsonl",))


def test_a_new_run_on_a_full_disk_says_no_checkpoint_was_written(test_dataset, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(torch, "save", no_space)
    run = tmp_path / "run"
    code = main(["train", "quick", f"data={test_dataset}", *TINY, "total_steps=80", "--run-dir", str(run)])
    (line,) = error_lines(capsys.readouterr().err)
    assert code == 2 and f"{run / 'checkpoints' / 'best.pt'}: cannot write, the disk is full" in line
    assert line.endswith("no checkpoint was written yet: free some space and run again")
    assert list((run / "checkpoints").iterdir()) == []


def test_a_metrics_line_that_does_not_fit_leaves_the_log_as_it_was(stopped_run, test_dataset, tmp_path,
                                                                  monkeypatch, capsys):
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc/self/fd to tell the log's writes apart")
    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    before = snapshot(run, skip=("config.yaml",))
    real_write = os.write

    def write(fd, data):
        if os.readlink(f"/proc/self/fd/{fd}").endswith("train.jsonl"):
            real_write(fd, bytes(data[:7]))  # half a line reaches the disk, then it is full
            raise enospc()
        return real_write(fd, data)

    monkeypatch.setattr(fileio.os, "write", write)
    code, lines = resume(run, test_dataset, capsys)
    monkeypatch.undo()
    check_kept(run, before, code, lines, f"{run / 'metrics' / 'train.jsonl'}: cannot write", test_dataset, capsys)


def test_tensorboard_on_a_full_disk_is_one_line_without_the_threads_traceback(stopped_run, test_dataset, tmp_path,
                                                                              monkeypatch, capsys):
    from tensorboard.summary.writer.record_writer import RecordWriter

    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    before = snapshot(run, skip=("config.yaml",))

    monkeypatch.setattr(RecordWriter, "write", no_space)  # called in TensorBoard's writer thread
    code, lines = resume(run, test_dataset, capsys)
    monkeypatch.undo()
    check_kept(run, before, code, lines, f"{run / 'tb'}: cannot write", test_dataset, capsys)


# ------------------------------------------------------------------------------------------ data builds
@pytest.mark.parametrize("where", ["hdf5", "scene file", "manifest"])
def test_a_build_on_a_full_disk_leaves_the_built_data_intact(test_dataset, tmp_path, monkeypatch, capsys, where):
    """Building one more scene (FloorPlan2) into the 4-scene dataset when the disk is full: HDF5's errno 28 in
    the scene's features, a full disk at its first JSON file, or at the manifest."""
    root = tmp_path / "ithor"
    shutil.copytree(test_dataset, root)
    before = snapshot(root)
    if where == "hdf5":
        def full(self, *args, **kwargs):
            raise OSError(errno.ENOSPC, HDF5_FULL)

        monkeypatch.setattr(h5py.Group, "create_dataset", full)
        names = f"{root / 'FloorPlan2' / 'features.h5'}: cannot write"
    else:
        folder = root / "FloorPlan2" if where == "scene file" else root
        real = Path.write_bytes

        def write_bytes(self, data):
            if self.parent != folder:
                return real(self, data)
            real(self, bytes(data)[: len(data) // 2])
            raise enospc()

        monkeypatch.setattr(Path, "write_bytes", write_bytes)
        names = f"{folder}{os.sep}" if where == "scene file" else f"{root / 'manifest.json'}: cannot write"
    capsys.readouterr()
    code = main(["data", "build", "--out", str(root), "--scenes", *TEST_SCENES, "FloorPlan2", "--workers", "1",
                 "--grids", "reconstructed", "--episodes-per-scene", "20"])
    monkeypatch.undo()
    lines = error_lines(capsys.readouterr().err)
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith("mtnav data: error: ") and names in lines[0] and "the disk is full" in lines[0]
    assert temps(root) == [] and not (root / "FloorPlan2" / ".complete").exists()
    after = snapshot(root)
    # a build rewrites the manifest (atomically) before its first scene; what it lists is the damaged-data rules'
    skip = () if where == "manifest" else ("manifest.json",)
    assert read_manifest(root) is not None
    assert {k: v for k, v in after.items() if k in before and k not in skip} == {
        k: v for k, v in before.items() if k not in skip}
    assert not any(k.startswith(f"FloorPlan2{os.sep}") and k.endswith((".h5", ".complete")) for k in after)
