"""The learning-curve study's runs on the test lists: the paper's orderings at 1.5-2M steps (issue #13).

    python benchmarks/curves_test.py [REPORT] [DATA]      (defaults: reports/curves, data/ithor)

`mtnav report curves` trains Baseline, IT+ST, DOA and MT far longer than the `standard` budget affords and
evaluates them on val. This evaluates each run's best-on-val checkpoint (and Random) on 250 test episodes of each
room type (1,000, as the field evaluates) into REPORT/test_evals/, then prints each agent's SR and SPL with the
report's 95 % two-level bootstrap interval and the paper's claims those experiments can test. The checkpoints
were chosen on val only; nothing here was tuned on test.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mtnav.evaluation.runner import evaluate
from mtnav.experiments.spec import load_budget, load_experiment
from mtnav.report.claims import check_claims, claims_markdown
from mtnav.report.intervals import interval


def main(report: str = "reports/curves", data: str = "data/ithor") -> None:
    out = Path(report)
    budget = load_budget("curves")
    evals: dict[str, list[dict]] = {}
    for name in budget.experiments:
        trains = load_experiment(name).trains
        for seed in budget.seeds_of(name):
            path = out / "test_evals" / name / f"seed{seed}.json"
            if not path.is_file():
                agent = str(out / "runs" / name / f"seed{seed}" / "checkpoints" / "best.pt") if trains else "random"
                evaluate(data, agent=agent, split="test", episodes=250, seed=seed, out=path)
            evals.setdefault(name, []).append(json.loads(path.read_text()))
    print("iTHOR test, 1,000 episodes a seed; mean over seeds [95 % two-level bootstrap interval]")
    for name, runs in evals.items():
        cells = []
        for metric in ("success", "spl"):
            iv = interval([[100 * e[metric] for e in r["episodes"]] for r in runs])
            cells.append(f"{'SR' if metric == 'success' else 'SPL'} {iv.mean:5.1f} [{iv.low:5.1f}, {iv.high:5.1f}]")
        seeds = ", ".join(f"{100 * r['summary']['success']:.1f}" for r in runs)
        print(f"  {name:10s} {'  '.join(cells)}   (SR by seed: {seeds})")
    claims = [c for c in check_claims(evals) if c["verdict"] != "missing"]
    print()
    print(claims_markdown(claims))


if __name__ == "__main__":
    main(*sys.argv[1:])
