"""When a run stops: at its maximum length, or earlier once its validation curve has flattened (the plateau rule).

A guessed length either wastes compute on a flat curve or cuts a rising one. The plateau rule stops a run when
the best val SR so far has not risen by ``delta`` points over the last ``window`` environment steps: at a
validation at step t >= ``min_steps``, with best(t) the best SR of the validations at steps <= t,

    stop  when  best(t) - best(t - window) < delta

where best(t - window) needs a validation at or before t - window (so the first decision comes one window after
the first validation). ``total_steps`` stays the maximum. Torch-free, so the rule is tested on synthetic curves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

Curve = Sequence[tuple[int, float]]  # (environment step, val SR in percent), in step order


@dataclass(frozen=True)
class PlateauRule:
    """Stop when the best val SR has risen by less than ``delta`` points over the last ``window`` steps."""

    window: int  # environment steps; 0 = the rule is off
    delta: float = 2.0  # SR points
    min_steps: int = 0  # never stop earlier than this

    @property
    def active(self) -> bool:
        return self.window > 0

    def reached(self, curve: Curve) -> bool:
        """Whether the run should stop at the last validation of ``curve``."""
        if not self.active or not curve:
            return False
        step = curve[-1][0]
        if step < self.min_steps:
            return False
        before = [sr for s, sr in curve if s <= step - self.window]
        if not before:
            return False
        return max(sr for _, sr in curve) - max(before) < self.delta

    def describe(self) -> str:
        if not self.active:
            return "no plateau rule"
        return (f"stop once the best val SR rose < {self.delta:g} points over {self.window:,} steps "
                f"(not before {self.min_steps:,})")


# The rule the release's-budget study (docs/results/budget/, issue #32) supports, for runs validated on all 1,000
# val episodes: the standard error of such a val SR is 1.1-1.6 points, so a gain must reach 3 points (about two of
# them) to count, over a window of 10M steps (the DOA of the study gained 4-5 points per 10M steps between 12M and
# 29M, 0.5 a million: a 5M window would have called that flat), and never before 10M steps (the peers leave the
# turning-in-place plateau between 3M and 8M). On the study's Baseline it stops at 22M (best 54.1 at 17M against 51.9
# by 12M); the DOA it never stops before 29M. The `release` report trains every row to its fixed 30M instead.
BUDGET_RULE = PlateauRule(window=10_000_000, delta=3.0, min_steps=10_000_000)


def stop_reason(rule: PlateauRule, curve: Curve, steps: int, total_steps: int, episodes: int,
                total_episodes: int) -> str | None:
    """Why a run at ``steps`` / ``episodes`` stops now (``plateau``, ``total_steps``, ``total_episodes``), or None."""
    if total_steps > 0 and steps >= total_steps:
        return "total_steps"
    if total_episodes > 0 and episodes >= total_episodes:
        return "total_episodes"
    if curve and curve[-1][0] == steps and rule.reached(curve):
        return "plateau"
    return None


__all__ = ["BUDGET_RULE", "Curve", "PlateauRule", "stop_reason"]
