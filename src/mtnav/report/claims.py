"""The paper's claims, each checked on a report's evaluations in two parts: direction and size.

A claim is an ordering of two experiments on one metric ("MT > DOA in SR on iTHOR"). Its two rows are compared on
the seeds both trained, paired by seed, with Student's t-interval on the per-seed differences
(:mod:`mtnav.report.verdicts`, which says why and measures the interval's coverage). **Direction**: reproduced /
contradicted / inconclusive as the interval lies above 0, below 0, or around it. **Size**: whether the paper's own
difference lies inside our interval (consistent, ours larger, ours smaller). A chain such as Baseline < DOA < MT
is checked link by link. Claims against Random are sanity rows: the paper does not make them, so they are listed
apart and never counted.

Claims whose experiments the report did not run (or whose evaluations are missing) are listed as ``missing``, those
whose runs have no episode that counts (a zero-shot claim on a list without unseen-class goals) as ``no episodes``,
and two rows that trained no common seed as ``no shared seed``, so the table always shows every claim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtnav.contracts import PAPER_METRICS, columns, unseen_classes
from mtnav.report import paper
from mtnav.report.tables import counted_episodes
from mtnav.report.verdicts import MAX_SEEDS, direction, paired, seeds_needed, size

NAMES = {"random": "Random", "baseline": "Baseline", "doa": "DOA", "mt": "MT", "it_st": "IT+ST",
         "it_st_nt": "IT+ST+NT", "it_st_nt_et": "IT+ST+NT+ET", "no_mtc": "MT without MTC",
         "no_rma": "MT without R_MA", "rma_all": "MT with R_MA all along", "mt_zs_18_4": "MT-ZS (18/4)",
         "mt_zs_14_8": "MT-ZS (14/8)"}
METRIC_NAMES = {key: label for label, key in columns(PAPER_METRICS)}


@dataclass(frozen=True)
class Claim:
    """``better`` beats ``worse`` on ``metric`` (lower is better for REP and CP); ``unseen``: zero-shot split."""

    group: str  # where the paper makes it
    better: str
    worse: str
    metric: str
    paper_better: float | None = None
    paper_worse: float | None = None
    unseen: str | None = None  # the zero-shot split whose unseen-class episodes alone count

    @property
    def lower_is_better(self) -> bool:
        return self.metric in ("rep", "cp")

    def text(self) -> str:
        where = "RoboTHOR" if self.better.startswith("robothor_") else "iTHOR"
        sign = "<" if self.lower_is_better else ">"
        extra = f", unseen classes of {self.unseen}" if self.unseen else ""
        return f"{_name(self.better)} {sign} {_name(self.worse)} in {METRIC_NAMES[self.metric]} ({where}{extra})"


def _name(exp: str) -> str:
    return NAMES.get(exp.removeprefix("robothor_"), exp)


def _t7(table: Mapping[str, Mapping[str, float]], method: str, metric: str) -> float | None:
    return table.get(method, {}).get(metric)


def paper_claims() -> list[Claim]:
    """The claims of Tables 1-5 and 7-8 this project can test, with the paper's two figures where it prints them."""
    claims: list[Claim] = []
    t1 = paper.TABLE1
    for prefix, table in (("", paper.TABLE7), ("robothor_", paper.TABLE8)):
        base = paper.TABLE1["baseline"] if not prefix else (None, None)
        figures = {"random": (None, None), "baseline": base[:2],
                   "doa": (_t7(table, "DOA", "success"), _t7(table, "DOA", "spl")),
                   "mt": (_t7(table, "MT", "success"), _t7(table, "MT", "spl"))}
        chain = ("random", "baseline", "doa", "mt")
        group = "Table 3/7" if not prefix else "Table 8"
        for worse, better in zip(chain, chain[1:]):
            for j, metric in enumerate(("success", "spl")):
                claims.append(Claim(group, prefix + better, prefix + worse, metric, figures[better][j],
                                    figures[worse][j]))
    chain = ("baseline", "it_st", "it_st_nt", "it_st_nt_et", "mt")
    for worse, better in zip(chain, chain[1:]):
        claims.append(Claim("Table 1", better, worse, "success", t1[better][0], t1[worse][0]))
    for other in ("no_mtc", "no_rma", "rma_all"):
        claims.append(Claim("Table 2", "mt", other, "success", paper.TABLE2["mt"][0], paper.TABLE2[other][0]))
    t5 = {k: dict(zip(("ssr", "nsnpl", "rep", "cp"), v)) for k, v in paper.TABLE5.items()}
    for metric in ("ssr", "nsnpl", "rep", "cp"):
        for other in ("doa", "baseline"):
            claims.append(Claim("Table 5", "mt", other, metric, t5["mt"][metric], t5[other][metric]))
    for split in ("18/4", "14/8"):
        exp = "mt_zs_" + split.replace("/", "_")
        zs, rnd = paper.TABLE9.get(("MT-ZS", split)), paper.TABLE9.get(("Random", split))
        claims.append(Claim("Table 4", exp, "random", "success", zs["unseen"]["success"] if zs else None,
                            rnd["unseen"]["success"] if rnd else None, unseen=split))
    return claims


SANITY_WORSE = ("random",)  # a claim against Random is a sanity row: the paper makes no such claim


def is_sanity(c: Claim) -> bool:
    """A row that checks the setup (an agent beats Random), listed apart and never counted as a reproduction."""
    return c.worse.removeprefix("robothor_") in SANITY_WORSE


SeedMeans = dict[int, float]  # seed -> the seed's mean over its counted test episodes, in percent


def seed_means(evals: Sequence[Mapping[str, Any]], metric: str, unseen: str | None) -> SeedMeans:
    """Each seed's mean of ``metric`` (percent) over its counted episodes, only unseen-class goals when ``unseen``
    is set. The seed is the one the evaluation records (its position where it records none)."""
    keep = set(unseen_classes(unseen)) if unseen else None
    out: SeedMeans = {}
    for i, ev in enumerate(evals):
        episodes = [e for e in ev.get("episodes", []) if keep is None or e.get("target") in keep]
        counted = counted_episodes(episodes, metric)
        if counted:
            seed = (ev.get("experiment") or {}).get("seed", i)
            out[int(seed)] = sum(v for _, v in counted) / len(counted)
    return out


def check_claims(evals: Mapping[str, Sequence[Mapping[str, Any]]], claims: Sequence[Claim] | None = None
                 ) -> list[dict[str, Any]]:
    """Each claim checked on ``evals`` (experiment -> its evaluations, one per seed), as the report's JSON rows."""
    means = {exp: {(c.metric, c.unseen): seed_means(evs, c.metric, c.unseen)
                   for c in (claims if claims is not None else paper_claims())}
             for exp, evs in evals.items()}
    return judge_claims(lambda exp, c: means.get(exp, {}).get((c.metric, c.unseen), {}), claims,
                        ran=lambda exp: bool(evals.get(exp)))


def judge_claims(lookup: Any, claims: Sequence[Claim] | None = None, ran: Any = None) -> list[dict[str, Any]]:
    """The rows of ``claims`` from ``lookup(experiment, claim) -> {seed: mean}``; ``ran(experiment)``: whether
    the report has evaluations of it (to tell ``no episodes`` from ``missing``)."""
    rows = []
    for c in claims if claims is not None else paper_claims():
        a, b = lookup(c.better, c), lookup(c.worse, c)
        row: dict[str, Any] = {
            "claim": c.text(), "group": c.group, "metric": c.metric, "better": c.better, "worse": c.worse,
            "sanity": is_sanity(c),
            "paper": None if c.paper_better is None or c.paper_worse is None else [c.paper_better, c.paper_worse],
            "ours": None, "seeds": [len(a), len(b)], "paired_seeds": [], "difference": None, "interval": None,
            "paper_difference": None, "direction": "missing", "size": "-", "detectable": None,
            "seeds_for_paper": None, "verdict": "missing"}
        if ran is not None and ran(c.better) and ran(c.worse) and not (a and b):
            row["direction"] = row["verdict"] = "no episodes"  # both ran, but no episode counts (no unseen goal)
        sign = -1.0 if c.lower_is_better else 1.0  # the claimed direction as a positive difference
        if row["paper"] is not None:
            row["paper_difference"] = round(sign * (row["paper"][0] - row["paper"][1]), 2)
        p = paired({s: sign * v for s, v in a.items()}, {s: sign * v for s, v in b.items()}) if a and b else None
        if a and b:
            row["ours"] = [round(float(np.mean(list(a.values()))), 2), round(float(np.mean(list(b.values()))), 2)]
        if p is not None:
            row.update(paired_seeds=list(p.seeds), difference=round(p.mean, 2),
                       interval=None if p.low is None else [round(p.low, 2), round(p.high, 2)],
                       direction=direction(p), size=size(p, row["paper_difference"]),
                       detectable=None if p.detectable is None else round(p.detectable, 1),
                       seeds_for_paper=seeds_needed(p.sd, row["paper_difference"]))
            row["verdict"] = row["direction"]
        elif a and b:
            row["direction"] = row["verdict"] = "no shared seed"
        rows.append(row)
    return rows


DIRECTIONS = ("reproduced", "contradicted", "inconclusive", "no shared seed", "no episodes", "missing")
SIZES = ("consistent", "ours larger", "ours smaller")


def summary_counts(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """Both parts of the verdicts of the paper's own claims (sanity rows apart), counted."""
    main = [r for r in rows if not r.get("sanity")]
    sized = [r for r in main if r.get("paper_difference") is not None and r.get("size") != "-"]
    return {"claims": {"total": len(main), "with_paper_figure": sum(r.get("paper_difference") is not None
                                                                     for r in main)},
            "direction": {v: n for v in DIRECTIONS if (n := sum(r["direction"] == v for r in main))},
            "size": {v: n for v in SIZES if (n := sum(r["size"] == v for r in sized))},
            "sanity": {v: n for v in DIRECTIONS if (n := sum(r["direction"] == v for r in rows if r.get("sanity")))}}


def _cell(r: Mapping[str, Any]) -> tuple[str, str, str, str, str]:
    ours = "-" if r["ours"] is None else f"{r['ours'][0]:.1f} vs {r['ours'][1]:.1f}"
    seeds = f" ({len(r['paired_seeds'])} paired seeds)" if r.get("paired_seeds") else ""
    if r["interval"] is not None:
        diff = f"{r['difference']:+.1f} [{r['interval'][0]:+.1f}, {r['interval'][1]:+.1f}]"
    elif r["difference"] is not None:
        diff = f"{r['difference']:+.1f} (one seed: no interval)"
    else:
        diff = "-"
    pap = "-" if r["paper"] is None else f"{r['paper'][0]:.1f} vs {r['paper'][1]:.1f} ({r['paper_difference']:+.1f})"
    detect = "-" if r.get("detectable") is None else f"{r['detectable']:.1f}"
    need = r.get("seeds_for_paper")
    if need is not None:
        detect += f"; paper's: {'>' + str(MAX_SEEDS) if need > MAX_SEEDS else need} seeds"
    return ours + seeds, diff, pap, detect, f"**{r['direction']}** / {r['size']}"


def claims_markdown(rows: Sequence[Mapping[str, Any]], coverage_rows: Sequence[Mapping[str, Any]] = ()) -> str:
    """The report's opening tables: the paper's claims (direction and size), then the sanity rows apart."""
    head = ["| claim | where | ours | difference (95 % paired t-interval) | paper | detectable | direction / size |",
            "|---|---|---|---|---|---|---|"]
    lines = list(head)
    for r in rows:
        if not r.get("sanity"):
            lines.append(f"| {r['claim']} | {r['group']} | " + " | ".join(_cell(r)) + " |")
    n = summary_counts(rows)
    lines += ["", "**Direction** (the interval excludes 0 on the paper's side): "
              + ", ".join(f"{k} {v}" for k, v in n["direction"].items()) + f" of {n['claims']['total']} claims. "
              "**Size** (the paper's difference lies in our interval), of the "
              f"{sum(n['size'].values())} with a paper figure and an interval: "
              + (", ".join(f"{k} {v}" for k, v in n["size"].items()) or "none") + "."]
    lines += ["", "The difference is the claimed direction (higher minus lower; for REP and CP lower minus higher), "
              "in points, over the seeds both rows trained, paired by seed; its interval is Student's t on the "
              "per-seed differences. *Detectable*: the smallest true difference these seeds find with 80 % power "
              "(5 %, two-sided), and how many seeds the paper's own difference would need at our spread."]
    if coverage_rows:
        lines.append("Coverage of a nominal 95 % interval on synthetic rows with a known difference (mtnav.report."
                     "verdicts.coverage): " + "; ".join(f"{c['seeds']} seeds: t-interval {100 * c['t_interval']:.1f} %, "
                                                       f"percentile bootstrap {100 * c['bootstrap']:.1f} %"
                                                       for c in coverage_rows) + ".")
    sanity = [r for r in rows if r.get("sanity")]
    if sanity:
        lines += ["", "Sanity rows (claims the paper does not make: an agent beats Random), never counted:", "",
                  *head]
        lines += [f"| {r['claim']} | {r['group']} | " + " | ".join(_cell(r)) + " |" for r in sanity]
    return "\n".join(lines)
