"""The claims table on hand-made evaluations whose verdicts are known in advance."""

from __future__ import annotations

from mtnav.contracts import seen_classes, unseen_classes
from mtnav.report.claims import Claim, check_claims, claims_markdown, paper_claims


def _eval(rows: list[dict]) -> dict:
    return {"episodes": rows}


def _episodes(n: int, **values) -> list[dict]:
    return [{"target": "Toaster", **values} for _ in range(n)]


def _mixed(n: int, rate: float, key: str = "success") -> list[dict]:
    hits = int(round(n * rate))
    return [{"target": "Toaster", key: 1.0 if i < hits else 0.0} for i in range(n)]


def test_a_clear_win_a_clear_loss_an_open_case_and_a_missing_run():
    evals = {"mt": [_eval(_mixed(200, 0.8)), _eval(_mixed(200, 0.7))],
             "doa": [_eval(_mixed(200, 0.3)), _eval(_mixed(200, 0.4))],
             "baseline": [_eval(_mixed(200, 0.9)), _eval(_mixed(200, 0.95))],
             "it_st": [_eval(_mixed(40, 0.52)), _eval(_mixed(40, 0.48))],
             "it_st_nt": [_eval(_mixed(40, 0.5)), _eval(_mixed(40, 0.5))]}
    claims = [Claim("t", "mt", "doa", "success"), Claim("t", "doa", "baseline", "success"),
              Claim("t", "it_st_nt", "it_st", "success"), Claim("t", "mt", "no_mtc", "success")]
    rows = check_claims(evals, claims, replicates=500)
    assert [r["reproduced"] for r in rows] == [True, False, None, None]
    assert [r["verdict"] for r in rows] == ["reproduced", "not reproduced", "inconclusive", "missing"]
    assert rows[0]["ours"] == [75.0, 35.0] and rows[0]["difference"] == 40.0  # means over seeds, in percent
    assert rows[0]["interval"][0] > 0 and rows[1]["interval"][1] < 0
    assert rows[2]["interval"][0] < 0 < rows[2]["interval"][1]
    assert rows[3]["ours"] is None and rows[3]["seeds"] == [2, 0]


def test_lower_is_better_for_rep_and_cp():
    evals = {"mt": [_eval(_episodes(50, rep=0.1, cp=0.2))], "doa": [_eval(_episodes(50, rep=0.5, cp=0.05))]}
    rep, cp = check_claims(evals, [Claim("t", "mt", "doa", "rep"), Claim("t", "mt", "doa", "cp")], replicates=200)
    assert rep["claim"] == "MT < DOA in REP (iTHOR)" and rep["reproduced"] is True and rep["difference"] == 40.0
    assert cp["reproduced"] is False and cp["difference"] == -15.0


def test_zero_shot_claims_count_only_unseen_class_goals():
    unseen, seen = unseen_classes("18/4")[0], seen_classes("18/4")[0]
    zs = [{"target": seen, "success": 1.0}] * 60 + [{"target": unseen, "success": 0.0}] * 60
    rnd = [{"target": seen, "success": 0.0}] * 60 + [{"target": unseen, "success": 0.2 * (i % 5 == 0)} for i in range(60)]
    [row] = check_claims({"mt_zs_18_4": [_eval(zs)], "random": [_eval(rnd)]},
                         [Claim("Table 4", "mt_zs_18_4", "random", "success", unseen="18/4")], replicates=300)
    assert row["ours"] == [0.0, 4.0]  # the seen-class successes do not count
    assert row["reproduced"] is False


def test_the_paper_claims_cover_the_issue_and_carry_the_papers_figures():
    texts = {c.text(): c for c in paper_claims()}
    for text in ("Baseline > Random in SR (iTHOR)", "MT > DOA in SPL (iTHOR)", "MT > DOA in SR (RoboTHOR)",
                 "IT+ST > Baseline in SR (iTHOR)", "MT > MT without MTC in SR (iTHOR)",
                 "MT > MT without R_MA in SR (iTHOR)", "MT > Baseline in SSR (iTHOR)", "MT < DOA in CP (iTHOR)",
                 "MT-ZS (14/8) > Random in SR (iTHOR, unseen classes of 14/8)"):
        assert text in texts, text
    mt_doa = texts["MT > DOA in SR (iTHOR)"]
    assert (mt_doa.paper_better, mt_doa.paper_worse) == (83.14, 74.32)  # Table 7
    markdown = claims_markdown(check_claims({}, replicates=10))
    assert markdown.count("**missing**") == len(texts) and f"Verdicts: {len(texts)} missing." in markdown
