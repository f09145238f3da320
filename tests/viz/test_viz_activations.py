"""The per-phase summary on hand-made recorded episodes whose answer is worked out here, and its CLI."""

from __future__ import annotations

import json

import pytest

from mtnav.viz.activations import phase_summary, save_summary_png
from mtnav.viz.episode import RecordingError

KEY = "0.00|0.00|0|0"


def episode(eid: str, first_seen: int, acts: dict[str, list[float]]) -> dict:
    """A recorded episode of LookUp collisions (the state never changes) with the given activations."""
    n = len(next(iter(acts.values())))
    return {"episode_id": eid, "scene": "FloorPlan21", "target": "Bowl", "success": 0.0, "spl": 0.0,
            "first_seen": first_seen, "ep_length": n,
            "steps": {"keys": [KEY] * (n + 1), "actions": [3] * n, "collided": [True] * n,
                      "detected": [[] for _ in range(n)], "target_conf": [0.0] * n, "activations": acts}}


# A: seen at step 2. z-scores: search rises, navigation falls -> navigation leads steps 0, 1, search 2, 3.
# B: never seen. search constant (z 0), navigation z = (-1, 1) -> search leads step 0, navigation step 1.
# C: one step: every z-score is 0 -> tied.
EPISODES = [
    episode("kitchen/0", 2, {"search": [1, 2, 3, 4], "navigation": [4, 3, 2, 1]}),
    episode("kitchen/1", -1, {"search": [0, 0], "navigation": [1, 3]}),
    episode("kitchen/2", -1, {"search": [5], "navigation": [7]}),
]


def test_phase_means_and_dominance_match_the_hand_count():
    t = phase_summary(EPISODES)
    assert t["steps"] == {"search": 5, "navigate": 2} and t["episodes"] == 3
    # search phase: A steps 0, 1; B steps 0, 1; C step 0.
    assert t["mean"]["search"] == pytest.approx({"search": (1 + 2 + 0 + 0 + 5) / 5,
                                                 "navigation": (4 + 3 + 1 + 3 + 7) / 5})
    assert t["mean"]["navigate"] == pytest.approx({"search": 3.5, "navigation": 1.5})
    assert t["dominant"]["search"] == pytest.approx({"search": 1 / 5, "navigation": 3 / 5})
    assert t["tied"]["search"] == pytest.approx(1 / 5)
    assert t["dominant"]["navigate"] == pytest.approx({"search": 1.0, "navigation": 0.0})
    assert t["tied"]["navigate"] == 0.0


def test_raw_scale_compares_raw_values():
    t = phase_summary(EPISODES, scale="raw")
    # raw: A steps 0, 1 navigation (4 > 1, 3 > 2); B both navigation; C navigation (7 > 5).
    assert t["dominant"]["search"] == pytest.approx({"search": 0.0, "navigation": 1.0})
    assert t["dominant"]["navigate"] == pytest.approx({"search": 1.0, "navigation": 0.0})  # 3 > 2, 4 > 1


def test_summary_errors_and_png(tmp_path):
    plain = [dict(e, steps={k: v for k, v in e["steps"].items() if k != "activations"}) for e in EPISODES]
    with pytest.raises(RecordingError, match="none of its 3 episode"):
        phase_summary(plain)
    with pytest.raises(RecordingError, match="no activations for 'obstacle'"):
        phase_summary(EPISODES, thinkings=["search", "obstacle"])
    with pytest.raises(ValueError, match="scale"):
        phase_summary(EPISODES, scale="minmax")
    t = phase_summary(EPISODES + plain[:1])
    assert t["skipped_without_activations"] == 1
    png = save_summary_png(tmp_path / "s.png", t).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000


def test_summary_cli(tmp_path, capsys):
    from mtnav.cli.main import main

    results = tmp_path / "results.json"
    results.write_text(json.dumps({"episodes": EPISODES}))
    assert main(["viz", "summary", str(results), "--out", str(tmp_path)]) == 0
    table = json.loads((tmp_path / "results_phases.json").read_text())
    assert table["dominant"]["navigate"]["search"] == 1.0
    assert (tmp_path / "results_phases.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    unrecorded = tmp_path / "plain.json"
    unrecorded.write_text(json.dumps({"episodes": [{"episode_id": "kitchen/0", "ep_length": 1}]}))
    assert main(["viz", "summary", str(unrecorded)]) == 2
    assert "kitchen/0 has no per-step data" in capsys.readouterr().err
    assert main(["viz", "summary", str(tmp_path / "nope.json")]) == 2
    assert "no such file" in capsys.readouterr().err
