"""Shared fixtures. The real AI2-THOR development data lives beside the repo at ../shared/data/thor/."""

from __future__ import annotations

import base64
import hashlib
import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
TIERS = ("slow", "data")  # the end-to-end tier: `python -m pytest --all` (CI runs it too)
SHARED_THOR = REPO.parent / "shared" / "data" / "thor"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--all", action="store_true",
                     help="also run the end-to-end tier (tests marked slow or data: trainings, reports, builds)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``python -m pytest`` is the fast tier; ``--all`` (or any ``-m``) decides otherwise."""
    if config.getoption("--all") or config.option.markexpr:
        return
    keep, drop = [], []
    for item in items:
        (drop if any(item.get_closest_marker(m) for m in TIERS) else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


@pytest.fixture(scope="session", autouse=True)
def _no_network_cache(tmp_path_factory):
    """Tests never download and never see the user's cache: an empty cache folder, downloads off (the env
    variables reach the CLI subprocesses too). Tests that want a wheel build one (tests/world/test_world_alfworld.py)."""
    saved = {k: os.environ.get(k) for k in ("MTNAV_CACHE_DIR", "MTNAV_NO_DOWNLOAD")}
    os.environ["MTNAV_CACHE_DIR"] = str(tmp_path_factory.mktemp("mtnav-cache"))
    os.environ["MTNAV_NO_DOWNLOAD"] = "1"
    yield
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def shared_thor() -> Path:
    """The shared real-data folder; tests that need it are skipped where it is absent."""
    if not SHARED_THOR.is_dir():
        pytest.skip(f"shared AI2-THOR data not found at {SHARED_THOR}")
    return SHARED_THOR


@pytest.fixture(scope="session")
def glove(tmp_path_factory) -> Path:
    """A GloVe text file with a 300-d vector for each class name (random, seeded): enough to build MT-ZS."""
    from mtnav.constants import TARGET_CLASSES

    path = tmp_path_factory.mktemp("glove") / "classes.300d.txt"
    rng = np.random.default_rng(0)
    path.write_text("".join(f"{c} " + " ".join(f"{v:.4f}" for v in rng.normal(size=300)) + "\n"
                            for c in TARGET_CLASSES))
    return path


@pytest.fixture(scope="session")
def test_dataset(tmp_path_factory) -> Path:
    """The 4-scene dataset built from the real iTHOR layouts (thor source, reconstructed grids), once per run."""
    from mtnav.testing.datasets import build_test_dataset

    return build_test_dataset(tmp_path_factory.mktemp("data") / "ithor4")


def _record_hash(data: bytes) -> str:
    return base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def write_wheel(path: Path, layouts: dict[str, object], dist: str = "alfworld-9.9", tamper: str | None = None) -> Path:
    """A wheel in alfworld's layout built here (no network): ``layouts`` maps a scene to what its
    ``FloorPlan{N}-layout.npy`` holds (an array, saved with np.save, or raw bytes). ``tamper`` names a scene whose
    bytes are changed after RECORD was written (a damaged wheel)."""
    files: dict[str, bytes] = {}
    for scene, value in layouts.items():
        if isinstance(value, bytes):
            data = value
        else:
            buf = io.BytesIO()
            np.save(buf, value, allow_pickle=True)
            data = buf.getvalue()
        files[f"alfworld/gen/layouts/{scene}-layout.npy"] = data
    files["alfworld/__init__.py"] = b""
    files[f"{dist}.dist-info/METADATA"] = b"Metadata-Version: 2.1\nName: alfworld\n"
    lines = [f"{name},sha256={_record_hash(data)},{len(data)}" for name, data in files.items()]
    files[f"{dist}.dist-info/RECORD"] = ("\n".join(lines + [f"{dist}.dist-info/RECORD,,"]) + "\n").encode()
    if tamper is not None:
        key = f"alfworld/gen/layouts/{tamper}-layout.npy"
        files[key] = files[key][:-8] + bytes(8)
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return path


@pytest.fixture
def make_wheel(tmp_path):
    """``make_wheel(layouts, name="w.whl", **kw)`` -> the path of a test-built alfworld wheel (``write_wheel``)."""
    def make(layouts: dict[str, object], name: str = "alfworld-9.9-py3-none-any.whl", **kw) -> Path:
        return write_wheel(tmp_path / name, layouts, **kw)
    return make




class _Notices:
    """The notices captured so far: ``messages`` (a live list) and ``text()`` to search across them."""

    def __init__(self, lines: list[str]) -> None:
        self.messages = lines

    def text(self) -> str:
        return "\n".join(self.messages)


@pytest.fixture
def notices():
    """The messages logged under ``mtnav`` (the notices the command line prints on stderr) during the test."""
    from mtnav.testing.logs import captured_log

    with captured_log() as lines:
        yield _Notices(lines)
