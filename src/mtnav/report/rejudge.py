"""The claims of a report already written, judged again under today's rule from its tables' per-seed values.

A report's JSON keeps, for every cell of its tables, each seed's value (its mean over that seed's test episodes),
in seed order. That is all the paired rule of :mod:`mtnav.report.verdicts` needs, so a report whose evaluations are
gone (another machine) can still be judged again: ``python -m mtnav.report.rejudge REPORT.json`` prints the claims
table. Its seeds are the budget's, in order (``seeds`` truncated to each experiment's ``seed_counts``).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mtnav.errors import BadFileError
from mtnav.report.claims import Claim, claims_markdown, judge_claims
from mtnav.report.verdicts import coverage

# (table key, the row's label, its occurrence among rows of that label) -> experiment
ROWS: dict[tuple[str, str, int], str] = {
    **{("table7", label, 0): exp for label, exp in (("Random", "random"), ("Baseline", "baseline"), ("DOA", "doa"),
                                                    ("MT", "mt"))},
    **{("table8", label, 0): "robothor_" + exp for label, exp in (("Random", "random"), ("Baseline", "baseline"),
                                                                  ("DOA", "doa"), ("MT", "mt"))},
    ("table1", "IT+ST", 0): "it_st", ("table1", "IT+ST+NT", 0): "it_st_nt", ("table1", "IT+ST+NT+ET", 0): "it_st_nt_et",
    ("table2", "MT → No MTC", 0): "no_mtc", ("table2", "MT → No R_MA", 0): "no_rma",
    ("table2", "R_B + R_MA (all episodes)", 0): "rma_all",
    ("table9", "MT-ZS", 0): "mt_zs_18_4", ("table9", "MT-ZS", 1): "mt_zs_14_8",
    ("table9", "Random", 0): "random@18/4", ("table9", "Random", 1): "random@14/8",
}
COLUMNS = {"success": ("SR", "unseen SR"), "spl": ("SPL",), "ssr": ("SSR",), "nsnpl": ("NSNPL",), "rep": ("REP",),
           "cp": ("CP",)}


def seed_values(report: Mapping[str, Any]) -> dict[str, dict[str, dict[int, float]]]:
    """experiment -> metric -> {seed: value} from a report JSON's tables."""
    budget = report.get("budget") or {}
    seeds = list(budget.get("seeds") or [])
    counts = budget.get("seed_counts") or {}
    out: dict[str, dict[str, dict[int, float]]] = {}
    for table in report.get("tables", []):
        seen: dict[str, int] = {}
        for row in table.get("rows", []):
            if row.get("source") != "ours":
                continue
            n = seen.get(row["label"], 0)
            seen[row["label"]] = n + 1
            exp = ROWS.get((table["key"], row["label"], n))
            if exp is None:
                continue
            base = exp.partition("@")[0]
            own = seeds[: counts.get(base, len(seeds))] if seeds else None
            for metric, labels in COLUMNS.items():
                for label in labels:
                    if label not in table.get("columns", []):
                        continue
                    cell = row["cells"][table["columns"].index(label)]
                    values = cell.get("values") if isinstance(cell, dict) else None
                    if values:
                        ids = own if own is not None and len(own) >= len(values) else list(range(len(values)))
                        out.setdefault(exp, {}).setdefault(metric, {}).update(
                            {int(s): float(v) for s, v in zip(ids, values)})
    return out


def rejudge(report: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The report's claims judged again from its tables."""
    values = seed_values(report)

    def lookup(exp: str, c: Claim) -> dict[int, float]:
        if c.unseen and exp == "random":
            exp = f"random@{c.unseen}"
        return values.get(exp, {}).get(c.metric, {})

    return judge_claims(lookup, ran=lambda exp: exp in values)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m mtnav.report.rejudge REPORT.json", file=sys.stderr)
        return 2
    path = Path(args[0])
    try:
        report = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise BadFileError(f"{path}: not a readable report JSON ({e})") from None
    print(claims_markdown(rejudge(report), [coverage(k, 2000) for k in (3, 5)]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
