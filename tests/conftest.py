"""Shared fixtures. The real AI2-THOR development data lives beside the repo at ../shared/data/thor/."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_THOR = REPO.parent / "shared" / "data" / "thor"


@pytest.fixture(scope="session", autouse=True)
def _no_network_cache(tmp_path_factory):
    """Tests never download and never see the user's cache: an empty cache folder, downloads off (the env
    variables reach the CLI subprocesses too). Tests that want a wheel build one (tests/test_world_alfworld.py)."""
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
def test_dataset(tmp_path_factory) -> Path:
    """The 4-scene dataset built from the real iTHOR layouts (thor source, reconstructed grids), once per run."""
    from mtnav.offline.build import build_test_dataset

    return build_test_dataset(tmp_path_factory.mktemp("data") / "ithor4")
