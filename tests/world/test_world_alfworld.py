"""Real iTHOR grids from an alfworld wheel the tests build themselves: reading, bad input, the cache, the download."""

from __future__ import annotations

import hashlib
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mtnav.world import alfworld_fetch
from mtnav.world.alfworld_grids import RealGridError, load_alfworld_reachable, read_real_grids, read_wheel

CELLS = np.array([[0.25, -1.0], [0.5, -1.0], [0.5000001, -0.75]])


def test_layouts_are_read_from_a_wheel_and_checked_against_its_record(make_wheel):
    wheel = make_wheel({"FloorPlan7": CELLS, "FloorPlan301": np.array([[1.0, 2.0]])})
    grids = read_wheel(wheel)
    assert sorted(grids.cells) == ["FloorPlan301", "FloorPlan7"]
    np.testing.assert_array_equal(grids.cells["FloorPlan7"], [[0.25, -1.0], [0.5, -1.0], [0.5, -0.75]])
    assert grids.version == "9.9" and grids.label == "alfworld-9.9"
    assert grids.sha256 == hashlib.sha256(wheel.read_bytes()).hexdigest()
    # Every other iTHOR scene is named as missing, so a build can say why it fell back.
    assert len(grids.problems) == 118 and grids.problems["FloorPlan1"] == f"not in {wheel.name}"


def test_a_damaged_layout_is_a_problem_of_its_scene_only(make_wheel):
    wheel = make_wheel({"FloorPlan7": CELLS, "FloorPlan8": CELLS}, tamper="FloorPlan8")
    grids = read_wheel(wheel)
    assert list(grids.cells) == ["FloorPlan7"]
    assert "FloorPlan8-layout.npy: damaged (its sha256 is not the one in RECORD)" in grids.problems["FloorPlan8"]


@pytest.mark.parametrize("value, message", [
    (np.zeros((4, 3)), r"want an \(n, 2\) numeric array"),
    (np.zeros((0, 2)), r"want an \(n, 2\) numeric array"),
    (np.array([{"x": 1}], dtype=object), "not a plain numeric .npy array"),
    (b"not an npy file at all", "not a plain numeric .npy array"),
    (np.array([[0.1, 0.5]]), "off the 0.25 m grid"),
])
def test_layouts_that_are_not_plain_cell_arrays_are_named(make_wheel, value, message):
    grids = read_wheel(make_wheel({"FloorPlan7": value, "FloorPlan9": CELLS}))
    assert "FloorPlan7" not in grids.cells and "FloorPlan9" in grids.cells
    assert "FloorPlan7-layout.npy" in grids.problems["FloorPlan7"]
    assert re.search(message, grids.problems["FloorPlan7"])


def test_foreign_and_broken_wheels_are_refused(tmp_path, make_wheel):
    with pytest.raises(RealGridError, match="not an alfworld wheel"):
        read_wheel(make_wheel({"FloorPlan7": CELLS}, name="other.whl", dist="textworld-1.0"))
    junk = tmp_path / "junk.whl"
    junk.write_bytes(b"PK not really a zip")
    with pytest.raises(RealGridError, match="not a wheel"):
        read_wheel(junk)
    with pytest.raises(RealGridError, match="without alfworld/gen/layouts"):
        read_wheel(make_wheel({}, name="empty.whl"))
    with pytest.raises(FileNotFoundError, match="no such alfworld wheel or layouts folder"):
        read_real_grids(tmp_path / "missing")


def test_an_unpacked_folder_works_too(tmp_path):
    folder = tmp_path / "layouts"
    folder.mkdir()
    np.save(folder / "FloorPlan7-layout.npy", CELLS)
    np.save(folder / "FloorPlan301-layout.npy", np.array([[1.0, 2.0]]))
    grids = load_alfworld_reachable(folder)
    assert sorted(grids) == ["FloorPlan301", "FloorPlan7"] and grids["FloorPlan7"][2] == [0.5, -0.75]
    np.save(folder / "FloorPlan1-layout.npy", np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"FloorPlan1-layout.npy: want an \(n, 2\)"):
        load_alfworld_reachable(folder)


class FakePip:
    """Stands in for ``python -m pip download``: checks the command, writes the given wheel into its -d folder."""

    def __init__(self, wheel: Path | None, returncode: int = 0, stderr: str = "") -> None:
        self.wheel, self.returncode, self.stderr, self.calls = wheel, returncode, stderr, []

    def __call__(self, cmd, **kw) -> subprocess.CompletedProcess:
        self.calls.append(cmd)
        assert cmd[1:4] == ["-m", "pip", "download"] and "--no-deps" in cmd and "--require-hashes" in cmd
        req = Path(cmd[cmd.index("-r") + 1]).read_text()
        assert req.startswith(alfworld_fetch.ALFWORLD_REQUIREMENT + " --hash=sha256:")
        if self.returncode == 0 and self.wheel is not None:
            out = Path(cmd[cmd.index("-d") + 1])
            out.mkdir(parents=True, exist_ok=True)
            (out / alfworld_fetch.ALFWORLD_WHEEL).write_bytes(self.wheel.read_bytes())
        return subprocess.CompletedProcess(cmd, self.returncode, "", self.stderr)


@pytest.fixture
def pinned(make_wheel, monkeypatch, tmp_path):
    """A test wheel that the fetcher takes for the pinned one, and an empty cache with downloads allowed."""
    wheel = make_wheel({"FloorPlan7": CELLS}, name="source.whl")
    monkeypatch.setattr(alfworld_fetch, "ALFWORLD_SHA256", hashlib.sha256(wheel.read_bytes()).hexdigest())
    monkeypatch.setenv("MTNAV_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("MTNAV_NO_DOWNLOAD", raising=False)
    return wheel


def test_the_wheel_is_downloaded_once_into_the_cache(pinned, tmp_path):
    pip = FakePip(pinned)
    first = alfworld_fetch.fetch_wheel(runner=pip)
    assert first.path == tmp_path / "cache" / "alfworld" / alfworld_fetch.ALFWORLD_WHEEL
    assert first.path.read_bytes() == pinned.read_bytes() and first.note.startswith("downloaded")
    assert [p.name for p in first.path.parent.iterdir()] == [alfworld_fetch.ALFWORLD_WHEEL]  # no temp left
    second = alfworld_fetch.fetch_wheel(runner=pip)
    assert second.path == first.path and second.note.startswith("cached") and len(pip.calls) == 1
    assert read_real_grids(second.path).cells["FloorPlan7"].shape == (3, 2)


def test_a_cached_file_that_is_not_the_pinned_wheel_is_fetched_again(pinned, tmp_path):
    dest = alfworld_fetch.wheel_cache_path()
    dest.parent.mkdir(parents=True)
    dest.write_bytes(b"half a download")
    got = alfworld_fetch.fetch_wheel(runner=FakePip(pinned))
    assert "not the pinned wheel" in got.note and got.path.read_bytes() == pinned.read_bytes()


def test_no_network_or_no_downloads_means_no_wheel_and_says_why(pinned, monkeypatch):
    pip = FakePip(None, 1, "ERROR: Could not find a version\nNetwork is unreachable")
    failed = alfworld_fetch.fetch_wheel(runner=pip)
    assert failed.path is None and "exit 1, no network?" in failed.note and "Could not find a version" in failed.note
    silent = alfworld_fetch.fetch_wheel(runner=FakePip(None))  # pip "succeeds" but leaves no wheel
    assert silent.path is None and "wrote no" in silent.note
    monkeypatch.setenv("MTNAV_NO_DOWNLOAD", "1")
    never = FakePip(pinned)
    off = alfworld_fetch.fetch_wheel(runner=never)
    assert off.path is None and "downloads are off" in off.note and never.calls == []
    assert alfworld_fetch.fetch_wheel(download=False, runner=never).path is None


def test_a_download_that_is_not_the_pinned_file_is_refused(pinned, make_wheel, monkeypatch):
    other = make_wheel({"FloorPlan8": CELLS}, name="impostor.whl")
    got = alfworld_fetch.fetch_wheel(runner=FakePip(other))
    assert got.path is None and "not the pinned one" in got.note
    assert not alfworld_fetch.wheel_cache_path().exists()
