"""Selection apart from what is reported: no report scores the episodes its checkpoints were chosen on."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtnav.constants import ROBOTHOR_REPORT, ROBOTHOR_SELECT, ROBOTHOR_VAL, scenes_for_split
from mtnav.experiments.spec import ExperimentError, load_budget
from mtnav.offline.splits import split_of

TINY = Path(__file__).parents[1] / "data" / "report_tiny.yaml"


def test_robothor_chooses_checkpoints_on_other_apartments_than_it_reports():
    """RoboTHOR has no test list and the paper reports its val apartments; training validated on the first 50
    episodes of the val list and the report scored its first 500. Now Val1 (5 apartments) is the val split and
    Val2-Val3 (10) the reported test split."""
    assert set(ROBOTHOR_SELECT) == {f"FloorPlan_Val1_{j}" for j in range(1, 6)}
    assert set(ROBOTHOR_SELECT).isdisjoint(ROBOTHOR_REPORT) and set(ROBOTHOR_SELECT) | set(ROBOTHOR_REPORT) == \
        set(ROBOTHOR_VAL)
    assert [split_of(s) for s in ("FloorPlan_Val1_3", "FloorPlan_Val2_1", "FloorPlan_Val3_5", "FloorPlan_Train4_2")] \
        == ["val", "test", "test", "train"]
    assert scenes_for_split("val", "robothor") == list(ROBOTHOR_SELECT)
    assert scenes_for_split("test", "robothor") == list(ROBOTHOR_REPORT)


@pytest.mark.parametrize("preset", ["smoke", "quick", "standard", "plateau", "paper", "budget"])
def test_no_shipped_report_scores_its_selection_episodes(preset):
    budget = load_budget(preset)
    assert all(ds.split == "test" for ds in budget.datasets.values())


def test_a_report_on_its_selection_episodes_is_refused_unless_it_says_why(tmp_path):
    text = TINY.read_text().replace("    split: test\n", "    split: val\n")
    (tmp_path / "overlap.yaml").write_text(text)
    with pytest.raises(ExperimentError, match="reported on the val split .* the episodes its checkpoint is chosen on"):
        load_budget(str(tmp_path / "overlap.yaml"))
    said = text.replace("    split: val\n", "    split: val\n    selection_overlap: a val study\n")
    (tmp_path / "said.yaml").write_text(said)
    assert load_budget(str(tmp_path / "said.yaml")).datasets["ithor"].selection_overlap == "a val study"
    # Random trains nothing and chooses no checkpoint: reporting it on val overlaps nothing
    only_random = text.replace("experiments: [random, mt, mt_zs_18_4]", "experiments: [random]").replace(
        "figure_experiment: mt", "figure_experiment: random")
    (tmp_path / "random.yaml").write_text(only_random)
    load_budget(str(tmp_path / "random.yaml"))
