"""Learning curves from run folders: mean and spread over seeds, matched by step (or by index for A3C)."""

from __future__ import annotations

import json

import pytest

from mtnav.cli.main import main
from mtnav.viz.curves import curve


def _run(folder, points):
    (folder / "metrics").mkdir(parents=True)
    lines = [json.dumps({"step": s, "success": v}) for s, v in points] + ["not json"]
    (folder / "metrics" / "val.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_curve_mean_and_band_over_common_steps(tmp_path):
    a = _run(tmp_path / "a", [(100, 0.1), (200, 0.3), (300, 0.5)])
    b = _run(tmp_path / "b", [(100, 0.3), (200, 0.5)])
    c = curve([a, b])
    assert c["steps"] == [100, 200] and c["seeds"] == 2
    assert c["mean"] == pytest.approx([20.0, 40.0])
    assert c["low"] == pytest.approx([10.0, 30.0]) and c["high"] == pytest.approx([30.0, 50.0])


def test_asynchronous_steps_are_matched_by_index(tmp_path):
    a = _run(tmp_path / "a", [(101, 0.2), (205, 0.4)])
    b = _run(tmp_path / "b", [(99, 0.4), (203, 0.6), (300, 0.9)])
    c = curve([a, b])
    assert c["steps"] == [100, 204] and c["mean"] == pytest.approx([30.0, 50.0])


def test_cli_writes_png_and_json(tmp_path, capsys):
    a = _run(tmp_path / "a", [(100, 0.1), (200, 0.3)])
    out = tmp_path / "c.png"
    assert main(["viz", "curves", f"x={a}", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads(out.with_suffix(".json").read_text())["curves"]["x"]["mean"] == pytest.approx([10.0, 30.0])
    assert main(["viz", "curves", f"y={tmp_path / 'none'}", "--out", str(out)]) != 0
    assert "no metrics/val.jsonl" in capsys.readouterr().err


def test_panels_per_metric_with_levels_and_markdown(tmp_path):
    from mtnav.viz.curves import curve_panels, curves_markdown

    def run(folder, points):
        (folder / "metrics").mkdir(parents=True)
        (folder / "metrics" / "val.jsonl").write_text(
            "".join(json.dumps({"step": s, "success": sr, "spl": spl}) + "\n" for s, sr, spl in points))
        return folder

    a = run(tmp_path / "a", [(1000, 0.1, 0.05), (2000, 0.3, 0.1)])
    b = run(tmp_path / "b", [(1000, 0.3, 0.15), (2000, 0.5, 0.2)])
    png, data = curve_panels(tmp_path / "p.png", {"mt": [a, b]}, levels={"random": {"success": 0.08, "spl": 0.04}})
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["spl"]["mt"]["mean"] == pytest.approx([10.0, 15.0])
    text = curves_markdown(data)
    assert "| 2,000 | 40.0 (30.0–50.0) |" in text and "| 1,000 | 10.0 (5.0–15.0) |" in text
    assert text.index("val SR") < text.index("val SPL")
    assert curve_panels(tmp_path / "q.png", {"mt": [tmp_path / "none"]})[0] is None
