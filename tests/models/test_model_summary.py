"""`mtnav model summary` and the model bench: readable table, last line one JSON object."""

from __future__ import annotations

import json

import pytest

from mtnav.cli.main import main
from mtnav.bench.model import bench_model
from mtnav.models.summary import model_summary


def test_summary_table_and_json(capsys) -> None:
    figures = model_summary("small", ["mtc=false"])
    lines = capsys.readouterr().out.strip().splitlines()
    last = json.loads(lines[-1])
    assert last == figures
    assert last["thinkings"] == ["intuition", "search", "navigation", "exploration", "obstacle"]
    assert last["parameters"] == sum(last["parts"].values()) and last["parts"]["collaboration (MTC)"] == 0
    assert last["logits_shape"] == [1, 6] and last["lstm_input"] == 49 * 8
    assert any(line.startswith("thinking/navigation") for line in lines)


def test_cli_model_summary(capsys) -> None:
    assert main(["model", "summary", "doa", "size=small"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["thinkings"] == ["intuition", "search"] and last["mtc"] is False and last["rma"] == "off"


def test_summary_names_the_inputs_and_the_whole_config(capsys) -> None:
    from mtnav.config.model_presets import preset_config

    assert main(["model", "summary", "baseline", "size=small"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["inputs"] == {"image": "intuition", "objects": "done_gate"}  # the target's confidence
    assert last["config"] == preset_config("baseline", ["size=small"]).to_dict()
    assert main(["model", "summary", "baseline", "size=small", "intuition_target=true", "done_logit_scale=0"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["inputs"] == {"image": "intuition", "target": "intuition"}
    assert last["config"]["intuition_target"] is True


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["mt", "thinkings=intuition,telepathy"], "unknown thinking 'telepathy'"),
        (["baseline", "mtc=true"], "mtc=true needs at least two thinkings"),
        (["small", "hidden=3"], "unknown model option 'hidden'"),
        (["nope"], "unknown model preset 'nope'"),
    ],
)
def test_cli_errors_name_the_problem(capsys, args: list[str], message: str) -> None:
    assert main(["model", "summary", *args]) == 2
    assert message in capsys.readouterr().err


def test_zero_shot_summary_without_embeddings_says_so(capsys) -> None:
    model_summary("mt_zs", ["size=small"])
    out = capsys.readouterr().out
    assert "random placeholders" in out and json.loads(out.strip().splitlines()[-1])["zero_shot"] is True


@pytest.mark.slow
def test_bench_reports_the_figures(capsys) -> None:
    figures = bench_model("small", quick=True)
    assert figures["threads"] == 2 and figures["forward_ms_b1"] > 0
    assert figures["steps_per_s_b64"] == pytest.approx(64 / figures["forward_ms_b64"] * 1000, rel=1e-3)
    assert "batch 64" in capsys.readouterr().out
