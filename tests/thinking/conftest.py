"""Installing an example plug-in (examples/*) into a folder of its own, and running mtnav with it on the path.

The example is installed with ``pip install --target`` (offline) from a copy, so the checkout stays clean, and
every step runs in a subprocess with that folder on ``PYTHONPATH``: no other test's process sees the plug-in.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@dataclass(frozen=True)
class Site:
    """A folder an example is installed into."""

    path: Path

    def run(self, *args: str, cwd: Path) -> str:
        """Run a command with the plug-in on the path; its stdout (a failure shows its stderr)."""
        env = {**os.environ, "PYTHONPATH": str(self.path)}
        done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout


@pytest.fixture(scope="module")
def install_example(tmp_path_factory) -> Callable[[str, str], Site]:
    """``install_example(folder, package)``: examples/<folder> installed into a new site folder."""
    def install(folder: str, package: str) -> Site:
        target, source = tmp_path_factory.mktemp("site"), tmp_path_factory.mktemp("example") / folder
        shutil.copytree(EXAMPLES / folder, source)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--no-index", "--target", str(target), str(source)], check=True, capture_output=True)
        assert (target / package).is_dir()
        return Site(target)

    return install
