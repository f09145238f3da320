"""The paper's tables computed from evaluation results: pure functions, no files, no plotting.

Each table is a list of rows of cells. Our cells are the mean and standard deviation (n - 1) over seeds of one
figure of each seed's evaluation, with the 95 % interval of that mean (a two-level bootstrap over the seeds and
the episodes behind the figure, :mod:`mtnav.report.intervals`) — the summary, a breakdown (per target class, per room type), or a subset of
episodes re-aggregated with the metrics module (seen / unseen classes for zero-shot). Rates are shown in percent,
episode time in seconds, episode length in steps. Rows from the paper sit under ours and are marked as the
paper's; a figure the paper does not report is left empty, never filled in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from mtnav.constants import ROOM_TYPES
from mtnav.contracts import LONG_PREFIX as L5
from mtnav.contracts import LONG_THRESHOLD, META_METRICS, PAPER_METRICS, RATES, columns, unseen_classes
from mtnav.env.aggregate import summarize
from mtnav.report import paper
from mtnav.report.intervals import interval

SR_SPL = (("SR", "success"), ("SPL", "spl"), ("SR L≥5", L5 + "success"), ("SPL L≥5", L5 + "spl"))
SIX = columns(PAPER_METRICS)
TWELVE = SIX + tuple((f"{label} L≥5", L5 + key) for label, key in SIX)
META = columns(META_METRICS)
THINKING_MARKS = ("IT", "ST", "NT", "ET", "OT")

# results of one evaluation (mtnav eval's JSON) per seed, per experiment
Evals = dict[str, list[dict[str, Any]]]


@dataclass(frozen=True)
class Cell:
    """A figure over seeds: mean, sample std (None with one seed), the per-seed values, in display units, and the
    95 % interval of the mean (two-level bootstrap over seeds and episodes; None where no episodes back it)."""

    mean: float | None
    std: float | None
    values: tuple[float, ...]
    low: float | None = None
    high: float | None = None

    @classmethod
    def of(cls, values: Sequence[float | None], episodes: Sequence[Sequence[float]] | None = None) -> "Cell":
        got = tuple(float(v) for v in values if v is not None and math.isfinite(float(v)))
        if not got:
            return cls(None, None, ())
        mean = sum(got) / len(got)
        std = math.sqrt(sum((v - mean) ** 2 for v in got) / (len(got) - 1)) if len(got) > 1 else None
        low = high = None
        if episodes and any(len(e) for e in episodes):
            iv = interval(episodes, n=CELL_REPLICATES)
            low, high = iv.low, iv.high
        return cls(mean, std, got, low, high)


CELL_REPLICATES = 500  # bootstrap replicates per table cell (the claims use 2,000)
EpisodePick = Callable[[dict[str, Any]], list[dict[str, Any]]]  # results -> the episodes a cell's figure averages


def episode_values(episodes: Sequence[dict[str, Any]], key: str) -> list[float]:
    """The per-episode values whose mean is the summary's ``key`` (the L>=5 subset for ``GreaterThan/5/...``), in
    display units; episodes where the metric is undefined (NSNPL without a sighting) are left out, as the mean does."""
    return [v for _, v in counted_episodes(episodes, key)]


def counted_episodes(episodes: Sequence[dict[str, Any]], key: str) -> list[tuple[dict[str, Any], float]]:
    """The episodes that count for ``key``, each with its value (see :func:`episode_values`)."""
    base, long = key.removeprefix(L5), key.startswith(L5)
    out = []
    for e in episodes:
        if long and e.get("best_length", 0) < LONG_THRESHOLD:
            continue
        v = display(base, e.get(base))
        if v is not None:
            out.append((e, v))
    return out


@dataclass
class Row:
    label: str
    cells: list[Cell | float | None]  # Cell: ours; float: the paper's or a difference; None: not reported
    source: str = "ours"  # ours | paper | delta
    lead: list[str] = field(default_factory=list)  # extra leading cells (e.g. the thinkings' check marks)
    missing: list[str] = field(default_factory=list)  # (experiment, seed) evaluations that were not there


@dataclass
class Table:
    key: str
    title: str
    columns: list[str]
    rows: list[Row]
    lead: list[str] = field(default_factory=lambda: ["Method"])
    notes: list[str] = field(default_factory=list)


def display(key: str, value: float | None) -> float | None:
    """A results value in the tables' units: rates ×100."""
    if value is None or not math.isfinite(float(value)):
        return None
    return 100.0 * float(value) if key.removeprefix(L5) in RATES else float(value)


Pick = Callable[[dict[str, Any]], dict[str, Any] | None]  # results -> the group of figures a cell reads


def all_episodes(results: dict[str, Any]) -> list[dict[str, Any]]:
    return list(results.get("episodes", []))


def cells_over_seeds(runs: list[dict[str, Any]], keys: Sequence[str], pick: Pick = lambda r: r["summary"],
                     episodes: EpisodePick | None = all_episodes) -> list[Cell | None]:
    """One :class:`Cell` per key: that figure of ``pick(results)`` in each seed's results, in display units, with
    its interval from the episodes ``episodes(results)`` picks (the same episodes ``pick``'s summary averages)."""
    out: list[Cell | None] = []
    chosen = [episodes(r) for r in runs] if episodes is not None else None
    for key in keys:
        per_seed = []
        for r in runs:
            group = pick(r)
            per_seed.append(None if group is None else display(key, group.get(key)))
        values = [episode_values(eps, key) for eps in chosen] if chosen is not None else None
        out.append(Cell.of(per_seed, values))
    return out


def _ours(label: str, evals: Evals, exp: str, keys: Sequence[str], missing: dict[str, list[str]],
          pick: Pick = lambda r: r["summary"], lead: list[str] | None = None,
          episodes: EpisodePick | None = all_episodes) -> Row:
    return Row(label, cells_over_seeds(evals.get(exp, []), keys, pick, episodes), "ours", list(lead or []),
               missing.get(exp, []))


def _paper(values: dict[str, float] | Sequence[float] | None, keys: Sequence[str], lead_width: int = 0,
           lead: list[str] | None = None) -> Row | None:
    if values is None:
        return None
    if not isinstance(values, dict):
        values = dict(zip(keys, values))
    return Row("paper", [values.get(k) for k in keys], "paper", list(lead) if lead else [""] * lead_width)


def _rows(*rows: Row | None) -> list[Row]:
    return [r for r in rows if r is not None]


# ------------------------------------------------------------------------------------------------------ tables
def table1(evals: Evals, missing: dict[str, list[str]]) -> Table:
    keys = [k for _, k in SR_SPL]
    rows: list[Row] = []
    for n, exp in enumerate(("baseline", "it_st", "it_st_nt", "it_st_nt_et", "mt"), start=1):
        marks = ["✓" if i < n else "" for i in range(5)]
        rows += _rows(_ours("+".join(THINKING_MARKS[:n]), evals, exp, keys, missing, lead=marks),
                      _paper(paper.TABLE1.get(exp), keys, 5))
    return Table("table1", "Table 1 — thinking ablation (iTHOR test)", [c for c, _ in SR_SPL], rows,
                 lead=["Method", *THINKING_MARKS],
                 notes=["Removing a thinking removes its reward term too; IT alone is the Baseline (no MTC, R_B)."])


def table2(evals: Evals, missing: dict[str, list[str]]) -> Table:
    keys = [k for _, k in SR_SPL]
    names = {"mt": "Complete MT", "no_mtc": "MT → No MTC", "no_rma": "MT → No R_MA", "rma_all": "R_B + R_MA (all episodes)"}
    rows: list[Row] = []
    for exp, label in names.items():
        rows += _rows(_ours(label, evals, exp, keys, missing), _paper(paper.TABLE2.get(exp), keys))
    return Table("table2", "Table 2 — MTC and meta-ability reward ablation (iTHOR test)", [c for c, _ in SR_SPL], rows)


COMPARISON = (("Random", "random", None), ("Baseline", "baseline", None), ("DOA", "doa", "DOA"), ("MT", "mt", "MT"))


def comparison(evals: Evals, missing: dict[str, list[str]], dataset: str) -> Table:
    """Tables 7 (iTHOR) and 8 (RoboTHOR): Random, Baseline, DOA, MT with all twelve figures and episode time."""
    keys = [k for _, k in TWELVE] + ["episode_time"]
    prefix, ref, number = ("", paper.TABLE7, 7) if dataset == "ithor" else ("robothor_", paper.TABLE8, 8)
    rows: list[Row] = []
    for label, exp, paper_name in COMPARISON:
        rows += _rows(_ours(label, evals, prefix + exp, keys, missing),
                      _paper(ref.get(paper_name) if paper_name else None, keys))
    where = "iTHOR test" if dataset == "ithor" else "RoboTHOR val"
    return Table(f"table{number}", f"Table {number} — comparison on {where}", [c for c, _ in TWELVE] + ["Time (s)"],
                 rows, notes=["Episode time: wall-clock seconds per episode of our evaluation (batched env and "
                              "policy on this machine's CPU), not comparable with the paper's simulator times."])


def table3(evals: Evals, missing: dict[str, list[str]]) -> Table:
    """Table 3: SR/SPL (ALL, L≥5) and episode time on iTHOR and RoboTHOR side by side."""
    keys = [k for _, k in SR_SPL] + ["episode_time"]
    rows: list[Row] = []
    for label, exp, paper_name in COMPARISON:
        ours = _ours(label, evals, exp, keys, missing)
        robo = _ours(label, evals, "robothor_" + exp, keys, missing)
        where = [f"iTHOR {m}" for m in ours.missing] + [f"RoboTHOR {m}" for m in robo.missing]
        rows.append(Row(label, ours.cells + robo.cells, "ours", [], where))
        if paper_name:
            p7, p8 = paper.TABLE7[paper_name], paper.TABLE8[paper_name]
            rows.append(Row("paper", [p7.get(k) for k in keys] + [p8.get(k) for k in keys], "paper"))
    cols = [c for c, _ in SR_SPL] + ["Time (s)"]
    return Table("table3", "Table 3 — iTHOR / RoboTHOR summary", [f"iTHOR {c}" for c in cols] + [f"RoboTHOR {c}" for c in cols],
                 rows)


def table5(evals: Evals, missing: dict[str, list[str]]) -> Table:
    """Table 5: the meta-ability metrics (ALL) of Baseline, DOA and MT, with the difference to the Baseline."""
    keys = [k for _, k in META]
    rows: list[Row] = []
    base = _ours("Baseline", evals, "baseline", keys, missing)
    for label, exp in (("Baseline", "baseline"), ("DOA", "doa"), ("MT", "mt")):
        ours = base if exp == "baseline" else _ours(label, evals, exp, keys, missing)
        rows.append(ours)
        if exp != "baseline":
            rows.append(Row("Δ vs Baseline", [_diff(a, b) for a, b in zip(ours.cells, base.cells)], "delta"))
        rows += _rows(_paper(paper.TABLE5.get(exp), keys))
    return Table("table5", "Table 5 — meta-ability metrics (iTHOR test, ALL)", [c for c, _ in META], rows,
                 notes=["SSR and NSNPL: higher is better; REP and CP: lower is better."])


def _diff(a: Cell | float | None, b: Cell | float | None) -> float | None:
    am = a.mean if isinstance(a, Cell) else a
    bm = b.mean if isinstance(b, Cell) else b
    return None if am is None or bm is None else am - bm


def zero_shot(evals: Evals, missing: dict[str, list[str]]) -> Table:
    """Tables 4 and 9: Random and MT-ZS on the unseen and the seen classes of each split (iTHOR test)."""
    keys = [k for _, k in SR_SPL] + ["ep_length"]
    rows: list[Row] = []
    for split, exp in (("18/4", "mt_zs_18_4"), ("14/8", "mt_zs_14_8")):
        unseen = set(unseen_classes(split))
        for label, name, paper_name in (("Random", "random", "Random"), ("MT-ZS", exp, "MT-ZS")):
            cells: list[Cell | float | None] = []
            for part in ("unseen", "seen"):
                keep = (lambda e, u=unseen: e["target"] in u) if part == "unseen" else (lambda e, u=unseen: e["target"] not in u)
                cells += cells_over_seeds(evals.get(name, []), keys, lambda r, k=keep: _subset_summary(r, k),
                                          lambda r, k=keep: [e for e in all_episodes(r) if k(e)])
            rows.append(Row(label, cells, "ours", [split], missing.get(name, [])))
            ref = paper.TABLE9[(paper_name, split)]
            rows.append(Row("paper", [ref["unseen"].get(k) for k in keys] + [ref["seen"].get(k) for k in keys],
                            "paper", [""]))
    cols = [c for c, _ in SR_SPL] + ["Length"]
    return Table("table9", "Tables 4 and 9 — zero-shot: unseen and seen classes (iTHOR test)",
                 [f"unseen {c}" for c in cols] + [f"seen {c}" for c in cols], rows, lead=["Method", "Split"],
                 notes=["Table 4 is the unseen half. Random is the same Random evaluation as Table 7, split by class.",
                        "MT-ZS trains on the seen classes only, with the detector blind to the unseen ones."])


def _subset_summary(results: dict[str, Any], keep: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    episodes = [e for e in results.get("episodes", []) if keep(e)]
    return summarize(episodes) if episodes else None


def per_target(evals: Evals, missing: dict[str, list[str]], exp: str) -> Table:
    """Tables 10 (DOA) and 11 (MT): every figure per target class on iTHOR test."""
    keys = [k for _, k in TWELVE] + ["ep_length"]
    ref, number, label = (paper.TABLE10, 10, "DOA") if exp == "doa" else (paper.TABLE11, 11, "MT")
    targets = sorted({t for r in evals.get(exp, []) for t in r["breakdown"]["target"]})
    rows: list[Row] = []
    for target in targets:
        rows += _rows(_ours(target, evals, exp, keys, missing, lambda r, t=target: r["breakdown"]["target"].get(t),
                            episodes=lambda r, t=target: [e for e in all_episodes(r) if e["target"] == t]),
                      _paper(ref.get(target), keys))
    return Table(f"table{number}", f"Table {number} — {label} per target class (iTHOR test)",
                 [c for c, _ in TWELVE] + ["Length"], rows, lead=["Target"])


def per_room(evals: Evals, missing: dict[str, list[str]]) -> Table:
    """Table 12: DOA and MT per room type, and their difference."""
    keys = [k for _, k in TWELVE] + ["ep_length"]
    rooms = [r for r in ROOM_TYPES if any(r in e["breakdown"]["room_type"] for x in ("doa", "mt")
                                          for e in evals.get(x, []))]
    rows: list[Row] = []
    for room in rooms:
        pick = lambda r, room=room: r["breakdown"]["room_type"].get(room)  # noqa: E731
        eps = lambda r, room=room: [e for e in all_episodes(r) if e["room_type"] == room]  # noqa: E731
        doa = _ours("DOA", evals, "doa", keys, missing, pick, [room], eps)
        mt = _ours("MT", evals, "mt", keys, missing, pick, [room], eps)
        rows += [doa, *_rows(_paper(paper.TABLE12.get((room, "DOA")), keys, lead=[room])), mt,
                 *_rows(_paper(paper.TABLE12.get((room, "MT")), keys, lead=[room])),
                 Row("MT − DOA", [_diff(a, b) for a, b in zip(mt.cells, doa.cells)], "delta", [room])]
    return Table("table12", "Table 12 — DOA and MT per room type (iTHOR test)", [c for c, _ in TWELVE] + ["Length"],
                 rows, lead=["Method", "Room"])


def titled_by_split(tables: list[Table], evals: Evals) -> list[Table]:
    """Titles that name the split the evaluations were run on. The paper's own are iTHOR test and RoboTHOR val,
    and a report that evaluates iTHOR on val must not print "iTHOR test" above its numbers."""
    for robothor, paper_split, label in ((False, "test", "iTHOR"), (True, "val", "RoboTHOR")):
        splits = {r.get("split") for e, runs in evals.items() if e.startswith("robothor_") == robothor for r in runs}
        if len(splits) != 1 or None in splits or paper_split in splits:
            continue  # the paper's split, none, or a mix: the title stays as the paper's
        split = splits.pop()
        for t in tables:
            if f"{label} {paper_split}" in t.title:
                t.title = t.title.replace(f"{label} {paper_split}", f"{label} {split}")
                t.notes.append(f"_Evaluated on {label} {split}; the paper's rows are its {label} {paper_split} "
                               "figures._")
    return tables


def all_tables(evals: Evals, missing: dict[str, list[str]]) -> list[Table]:
    """Every table whose experiments the results hold, in the paper's order, titled with their split."""
    have = set(evals) | set(missing)
    out: list[Table] = []
    if {"baseline", "it_st", "it_st_nt", "it_st_nt_et", "mt"} <= have:
        out.append(table1(evals, missing))
    if {"mt", "no_mtc", "no_rma", "rma_all"} <= have:
        out.append(table2(evals, missing))
    if {"random", "baseline", "doa", "mt"} <= have and {f"robothor_{e}" for e in ("random", "baseline", "doa", "mt")} <= have:
        out.append(table3(evals, missing))
    if {"random", "mt_zs_18_4", "mt_zs_14_8"} <= have:
        out.append(zero_shot(evals, missing))
    if {"baseline", "doa", "mt"} <= have:
        out.append(table5(evals, missing))
    if {"random", "baseline", "doa", "mt"} <= have:
        out.append(comparison(evals, missing, "ithor"))
    if {f"robothor_{e}" for e in ("random", "baseline", "doa", "mt")} <= have:
        out.append(comparison(evals, missing, "robothor"))
    for exp in ("doa", "mt"):
        if exp in have:
            out.append(per_target(evals, missing, exp))
    if {"doa", "mt"} <= have:
        out.append(per_room(evals, missing))
    return titled_by_split(out, evals)
