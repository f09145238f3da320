"""Shared fixtures. The real AI2-THOR development data lives beside the repo at ../shared/data/thor/."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_THOR = REPO.parent / "shared" / "data" / "thor"


@pytest.fixture(scope="session")
def shared_thor() -> Path:
    """The shared real-data folder; tests that need it are skipped where it is absent."""
    if not SHARED_THOR.is_dir():
        pytest.skip(f"shared AI2-THOR data not found at {SHARED_THOR}")
    return SHARED_THOR


@pytest.fixture(scope="session")
def test_dataset(tmp_path_factory) -> Path:
    """The 4-scene dataset built from the real iTHOR layouts (thor source, reconstructed grids), once per run."""
    from mtnav.testing.datasets import build_test_dataset

    return build_test_dataset(tmp_path_factory.mktemp("data") / "ithor4")
