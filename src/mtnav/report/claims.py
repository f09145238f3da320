"""The paper's claims, each checked on a report's evaluations with a 95 % interval and a verdict.

A claim is an ordering of two experiments on one metric ("MT > DOA in SR on iTHOR"). It is judged on the
bootstrap of the difference of their means (:func:`mtnav.report.intervals.difference`: seeds and the test scenes
within each room type resampled, one scene draw for both sides; each row also keeps
the two-level interval without scenes, so the report can say what the scene level changed): **reproduced** when the whole interval lies on the claimed side of 0, **not
reproduced** when it lies wholly on the other side (or at 0), **inconclusive** otherwise — too few seeds or
episodes to tell. A chain such as Random < Baseline < DOA < MT is checked link by link.

Claims whose experiments the report did not run (or whose evaluations are missing) are listed with verdict
``missing``, and those whose runs have no episode that counts (a zero-shot claim on a list without unseen-class
goals) with ``no episodes``; ``reproduced`` is None for both, so the table always shows every claim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mtnav.contracts import PAPER_METRICS, columns, unseen_classes
from mtnav.report import paper
from mtnav.report.intervals import difference, verdict
from mtnav.report.tables import counted_episodes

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


@dataclass
class Sample:
    """One experiment's evaluated episodes for a claim: per seed, the values (percent) and the scenes."""

    values: list[list[float]]
    scenes: list[list[str]]
    rooms: dict[str, str]  # scene -> room type: the strata scenes are drawn within

    def __bool__(self) -> bool:
        return bool(self.values)


def _per_seed(evals: Sequence[Mapping[str, Any]], metric: str, unseen: str | None) -> Sample:
    """Each seed's per-episode values of ``metric`` (percent), only unseen-class goals when ``unseen`` is set."""
    keep = set(unseen_classes(unseen)) if unseen else None
    sample = Sample([], [], {})
    for ev in evals:
        episodes = [e for e in ev.get("episodes", []) if keep is None or e.get("target") in keep]
        counted = counted_episodes(episodes, metric)
        if counted:
            sample.values.append([v for _, v in counted])
            sample.scenes.append([str(e.get("scene")) for e, _ in counted])
            sample.rooms.update({str(e.get("scene")): str(e.get("room_type", "")) for e, _ in counted})
    return sample


def _has_scenes(*samples: Sample) -> bool:
    """Scenes are a level only when every episode names one and there are several scenes to draw."""
    names = {s for x in samples for w in x.scenes for s in w}
    return "None" not in names and len(names) > 1


def check_claims(evals: Mapping[str, Sequence[Mapping[str, Any]]], claims: Sequence[Claim] | None = None,
                 replicates: int = 2000, scenes: bool = True) -> list[dict[str, Any]]:
    """Each claim checked on ``evals`` (experiment -> its evaluations, one per seed), as the report's JSON rows.

    ``scenes``: the interval also resamples the test scenes (within room types), drawn once for both sides;
    False gives the two-level interval over seeds and episodes alone."""
    rows = []
    for c in claims if claims is not None else paper_claims():
        a, b = _per_seed(evals.get(c.better, []), c.metric, c.unseen), _per_seed(evals.get(c.worse, []), c.metric, c.unseen)
        row: dict[str, Any] = {
            "claim": c.text(), "group": c.group, "metric": c.metric, "better": c.better, "worse": c.worse,
            "paper": None if c.paper_better is None or c.paper_worse is None else [c.paper_better, c.paper_worse],
            "reproduced": None, "verdict": "missing", "ours": None, "interval": None,
            "seeds": [len(a.values), len(b.values)], "scene_level": bool(scenes and a and b and _has_scenes(a, b))}
        if evals.get(c.better) and evals.get(c.worse) and not (a and b):
            row["verdict"] = "no episodes"  # both ran, but no evaluated episode counts (e.g. no unseen-class goal)
        if a and b:
            # the claimed direction as a positive difference: better - worse, or worse - better for REP/CP
            first, second = (b, a) if c.lower_is_better else (a, b)
            if row["scene_level"]:
                d = difference(first.values, second.values, replicates, scenes_a=first.scenes,
                               scenes_b=second.scenes, stratum={**first.rooms, **second.rooms})
            else:
                d = difference(first.values, second.values, replicates)
            mean_a = sum(sum(s) / len(s) for s in a.values) / len(a.values)
            mean_b = sum(sum(s) / len(s) for s in b.values) / len(b.values)
            held = verdict(d)
            if row["scene_level"]:  # the two-level interval beside it: what resampling scenes changed
                d2 = difference(first.values, second.values, replicates)
                row["interval_without_scenes"] = [round(d2.low, 2), round(d2.high, 2)]
                row["verdict_without_scenes"] = {True: "reproduced", False: "not reproduced",
                                                 None: "inconclusive"}[verdict(d2)]
            row.update(ours=[round(mean_a, 2), round(mean_b, 2)], difference=round(d.mean, 2),
                       interval=[round(d.low, 2), round(d.high, 2)], reproduced=held,
                       verdict={True: "reproduced", False: "not reproduced", None: "inconclusive"}[held])
        rows.append(row)
    return rows


def claims_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The report's opening table: claim, our two means, the difference's 95 % interval, the paper's, verdict."""
    lines = ["| claim | where | ours | difference (95 % interval) | paper | verdict |", "|---|---|---|---|---|---|"]
    for r in rows:
        ours = "-" if r["ours"] is None else f"{r['ours'][0]:.1f} vs {r['ours'][1]:.1f}"
        diff = "-" if r["interval"] is None else f"{r['difference']:+.1f} [{r['interval'][0]:+.1f}, {r['interval'][1]:+.1f}]"
        pap = "-" if r["paper"] is None else f"{r['paper'][0]:.1f} vs {r['paper'][1]:.1f}"
        seeds = f" ({r['seeds'][0]}/{r['seeds'][1]} seeds)" if r["ours"] is not None else ""
        lines.append(f"| {r['claim']} | {r['group']} | {ours}{seeds} | {diff} | {pap} | **{r['verdict']}** |")
    counts = {v: sum(r["verdict"] == v for r in rows)
              for v in ("reproduced", "not reproduced", "inconclusive", "no episodes", "missing")}
    scened = [r for r in rows if r.get("scene_level")]
    how = ("the bootstrap over seeds and test scenes (scenes drawn within room types, one draw for both sides, "
           "each with its episodes as evaluated)"
           if scened else "the two-level bootstrap over seeds and episodes")
    lines += ["", "Verdicts: " + ", ".join(f"{n} {v}" for v, n in counts.items() if n) + ". The difference is the "
              "claimed direction (higher minus lower, or for REP and CP lower minus higher), in points; its interval "
              f"is {how}."]
    if scened:
        changed = [r["claim"] for r in scened if r["verdict_without_scenes"] != r["verdict"]]
        widen = [(r["interval"][1] - r["interval"][0]) / max(r["interval_without_scenes"][1]
                                                             - r["interval_without_scenes"][0], 1e-9) for r in scened]
        lines.append(f"Resampling scenes widens the {len(scened)} intervals it applies to by {min(widen):.2f}-"
                     f"{max(widen):.2f}x (median {sorted(widen)[len(widen) // 2]:.2f}x) against seeds and episodes "
                     f"alone, and changes {len(changed)} verdict(s)" + (": " + "; ".join(changed) if changed else "")
                     + ".")
    return "\n".join(lines)
