"""The claims table on hand-made evaluations whose verdicts are worked out by hand."""

from __future__ import annotations

import pytest

from mtnav.contracts import seen_classes, unseen_classes
from mtnav.report.claims import Claim, check_claims, claims_markdown, judge_claims, paper_claims, summary_counts


def _eval(rows: list[dict], seed: int | None = None) -> dict:
    return {"episodes": rows, **({"experiment": {"seed": seed}} if seed is not None else {})}


def _episodes(n: int, **values) -> list[dict]:
    return [{"target": "Toaster", **values} for _ in range(n)]


def _mixed(n: int, rate: float, key: str = "success") -> list[dict]:
    hits = int(round(n * rate))
    return [{"target": "Toaster", key: 1.0 if i < hits else 0.0} for i in range(n)]


def _rows(rates: dict[str, list[float]]) -> dict[str, list[dict]]:
    return {exp: [_eval(_mixed(100, r), seed) for seed, r in enumerate(rs)] for exp, rs in rates.items()}


def test_direction_and_size_on_hand_worked_seeds():
    """MT 50/60/70 against DOA 40/45/50 (seeds 0-2): differences 10, 15, 20, mean 15, sd 5; t(0.975, 2) = 4.303,
    so 15 +- 4.303 x 5 / sqrt(3) = [2.58, 27.42]: direction reproduced; the paper's +8.8 lies inside: consistent.
    Detectable: (4.303 + t(0.80, 2) = 1.061) x 2.887 = 15.5 points."""
    claims = [Claim("t", "mt", "doa", "success", 83.14, 74.32), Claim("t", "doa", "baseline", "success", 74.3, 43.5),
              Claim("t", "it_st_nt", "it_st", "success", 79.6, 75.9), Claim("t", "mt", "no_mtc", "success")]
    rows = check_claims(_rows({"mt": [0.5, 0.6, 0.7], "doa": [0.4, 0.45, 0.5], "baseline": [0.9, 0.95, 0.92],
                               "it_st": [0.5, 0.6, 0.4], "it_st_nt": [0.55, 0.5, 0.5]}), claims)
    mt = rows[0]
    assert mt["ours"] == [60.0, 45.0] and mt["difference"] == 15.0 and mt["paired_seeds"] == [0, 1, 2]
    assert mt["interval"] == pytest.approx([2.58, 27.42], abs=0.01)
    assert (mt["direction"], mt["size"], mt["detectable"]) == ("reproduced", "consistent", 15.5)
    assert mt["paper_difference"] == 8.82
    # DOA 40/45/50 against the Baseline's 90/95/92: -49 +- a few points, the paper's +30.8 far above it
    assert (rows[1]["direction"], rows[1]["size"]) == ("contradicted", "ours smaller")
    # 55/50/50 against 50/60/40: differences +5, -10, +10: around 0
    assert rows[2]["direction"] == "inconclusive" and rows[2]["interval"][0] < 0 < rows[2]["interval"][1]
    assert rows[3]["direction"] == "missing" and rows[3]["ours"] is None and rows[3]["seeds"] == [3, 0]


def test_rows_are_paired_by_seed_and_unshared_seeds_are_left_out():
    """MT seeds 0, 1, 2 against a row of seeds 0, 1: only 0 and 1 pair, whatever seed 2 scored."""
    evals = {"mt": [_eval(_mixed(100, r), s) for s, r in ((0, 0.6), (1, 0.7), (2, 0.99))],
             "no_mtc": [_eval(_mixed(100, r), s) for s, r in ((1, 0.6), (0, 0.5))]}
    [row] = check_claims(evals, [Claim("t", "mt", "no_mtc", "success", 83.1, 82.3)])
    assert row["paired_seeds"] == [0, 1] and row["difference"] == 10.0 and row["seeds"] == [3, 2]
    assert row["interval"] == pytest.approx([10.0, 10.0])  # both seeds +10: no spread


def test_one_shared_seed_gives_no_interval():
    [row] = check_claims({"mt": [_eval(_mixed(50, 0.8), 0)], "doa": [_eval(_mixed(50, 0.3), 0)]},
                         [Claim("t", "mt", "doa", "success", 83.1, 74.3)])
    assert row["difference"] == 50.0 and row["interval"] is None
    assert (row["direction"], row["size"]) == ("inconclusive", "-")


def test_lower_is_better_for_rep_and_cp():
    evals = {"mt": [_eval(_episodes(50, rep=0.1 + 0.01 * s, cp=0.2), s) for s in range(3)],
             "doa": [_eval(_episodes(50, rep=0.5, cp=0.05 + 0.01 * s), s) for s in range(3)]}
    rep, cp = check_claims(evals, [Claim("t", "mt", "doa", "rep"), Claim("t", "mt", "doa", "cp")])
    assert rep["claim"] == "MT < DOA in REP (iTHOR)" and rep["direction"] == "reproduced" and rep["difference"] == 39.0
    assert cp["direction"] == "contradicted" and cp["difference"] == -14.0


def test_zero_shot_claims_count_only_unseen_class_goals_and_are_sanity_rows():
    unseen, seen = unseen_classes("18/4")[0], seen_classes("18/4")[0]
    zs = [{"target": seen, "success": 1.0}] * 60 + [{"target": unseen, "success": 0.0}] * 60
    rnd = [{"target": seen, "success": 0.0}] * 60 + [{"target": unseen, "success": 0.2 * (i % 5 == 0)} for i in range(60)]
    [row] = check_claims({"mt_zs_18_4": [_eval(zs)], "random": [_eval(rnd)]},
                         [Claim("Table 4", "mt_zs_18_4", "random", "success", unseen="18/4")])
    assert row["ours"] == [0.0, 4.0]  # the seen-class successes do not count
    assert row["sanity"] is True


def test_sanity_rows_are_listed_apart_and_never_counted():
    evals = _rows({"random": [0.1, 0.12, 0.11], "baseline": [0.4, 0.45, 0.5], "doa": [0.6, 0.62, 0.61]})
    claims = [Claim("Table 3/7", "baseline", "random", "success"), Claim("Table 3/7", "doa", "baseline", "success",
                                                                         74.3, 43.5)]
    rows = check_claims(evals, claims)
    counts = summary_counts(rows)
    assert counts["direction"] == {"reproduced": 1} and counts["sanity"] == {"reproduced": 1}
    assert counts["size"] == {"ours smaller": 1}  # +16 [+..]: the paper's +30.8 is above our interval
    md = claims_markdown(rows)
    main, sanity = md.split("Sanity rows")
    assert "DOA > Baseline" in main and "Baseline > Random" not in main and "Baseline > Random" in sanity
    assert "reproduced 1 of 1 claims" in main


def test_judge_claims_takes_per_seed_means_directly():
    means = {"mt": {0: 80.0, 1: 78.0, 2: 86.0}, "doa": {0: 44.0, 1: 51.0, 2: 36.0}}
    [row] = judge_claims(lambda exp, c: means.get(exp, {}), [Claim("t", "mt", "doa", "success", 83.14, 74.32)])
    assert row["difference"] == pytest.approx(37.67, abs=0.01) and row["size"] == "ours larger"


def test_the_paper_claims_cover_the_issue_and_carry_the_papers_figures():
    texts = {c.text(): c for c in paper_claims()}
    for text in ("Baseline > Random in SR (iTHOR)", "MT > DOA in SPL (iTHOR)", "MT > DOA in SR (RoboTHOR)",
                 "IT+ST > Baseline in SR (iTHOR)", "MT > MT without MTC in SR (iTHOR)",
                 "MT > MT without R_MA in SR (iTHOR)", "MT > Baseline in SSR (iTHOR)", "MT < DOA in CP (iTHOR)",
                 "MT-ZS (14/8) > Random in SR (iTHOR, unseen classes of 14/8)"):
        assert text in texts, text
    mt_doa = texts["MT > DOA in SR (iTHOR)"]
    assert (mt_doa.paper_better, mt_doa.paper_worse) == (83.14, 74.32)  # Table 7
    markdown = claims_markdown(check_claims({}))
    assert markdown.count("**missing**") == len(texts)
    assert f"missing {sum(not t.startswith(('Baseline > Random', 'MT-ZS')) for t in texts)} of" in markdown


def test_a_written_report_is_judged_again_from_its_tables_per_seed_values():
    """A report JSON whose evaluations are gone: its table cells keep each seed's value in seed order, and the
    budget says which seeds (Table 2's rows trained seeds 0 and 1 only)."""
    from mtnav.report.rejudge import rejudge, seed_values

    def row(label, values, source="ours"):
        return {"label": label, "source": source, "cells": [{"values": values}]}

    report = {"budget": {"seeds": [0, 1, 2], "seed_counts": {"no_mtc": 2}},
              "tables": [{"key": "table7", "columns": ["SR"], "rows": [row("DOA", [40.0, 45.0, 50.0]),
                                                                       row("paper", [74.3], "paper"),
                                                                       row("MT", [50.0, 60.0, 70.0])]},
                         {"key": "table2", "columns": ["SR"], "rows": [row("MT → No MTC", [45.0, 55.0])]}]}
    values = seed_values(report)
    assert values["mt"]["success"] == {0: 50.0, 1: 60.0, 2: 70.0} and values["no_mtc"]["success"] == {0: 45.0, 1: 55.0}
    rows = {r["claim"]: r for r in rejudge(report)}
    mt_doa = rows["MT > DOA in SR (iTHOR)"]
    assert mt_doa["interval"] == pytest.approx([2.58, 27.42], abs=0.01) and mt_doa["size"] == "consistent"
    no_mtc = rows["MT > MT without MTC in SR (iTHOR)"]
    assert no_mtc["paired_seeds"] == [0, 1] and no_mtc["difference"] == 5.0
    assert rows["MT > DOA in SPL (iTHOR)"]["direction"] == "no episodes"  # the table has no SPL column
