"""The command line starts without importing torch (the configs and presets it lists are torch-free)."""

from __future__ import annotations

import subprocess
import sys


def test_help_does_not_import_torch():
    code = "import sys, mtnav.cli.main as m; m.build_parser(); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


def test_help_lists_the_presets_of_the_registries():
    from mtnav.cli.main import build_parser
    from mtnav.config.model_presets import preset_names
    from mtnav.config.train_presets import train_preset_names

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    model_help = next(a for a in sub["model"]._actions if a.dest == "model_command").choices["summary"].format_help()
    assert ", ".join(preset_names()) in " ".join(model_help.split())
    assert ", ".join(train_preset_names()) in sub["train"].format_help()
