"""Per-episode metrics of object navigation: SR, SPL and the paper's four meta-ability metrics.

Everything here is a pure function of an :class:`EpisodeRecord`, so a metric can be checked on a trajectory
written by hand, and the env, the vector env and the eval runner all score episodes the same way.

Conventions (the paper's appendix "Meta-Ability Metrics", with the field's counting):

- ``L`` (``ep_length``) is the number of actions taken, the final Done included; ``L*`` (``best_length``) is the
  shortest path from the start in *nodes* (actions including Done), so an oracle has ``L == L*``.
- SPL = Suc · L* / max(L, L*).
- The "navigate to" phase begins at ``first_seen``, the first frame (index into ``states``) in which the target
  is seen; SSR is whether that frame exists. Its shortest length ``L*Nav`` is the shortest path in nodes from
  ``states[first_seen]``, its length ``L_Nav = L - first_seen`` (the actions taken from that frame on). NSNPL of an
  episode = Suc · L*Nav / max(L_Nav, L*Nav); it is undefined (NaN; ``nav_length`` and ``nav_best_length`` −1) for
  an episode that never sees the target, which the aggregate leaves out of the mean (the paper divides by F_Nav,
  the episodes that see it). Undefined values are NaN / −1 rather than None so every episode's dict has the same
  types (Gymnasium stacks infos into typed arrays); the results JSON writes them as null.
- REP, two definitions, both reported. ``rep`` is the appendix's formula, (L − RS) / L, RS the distinct states of
  the episode (the start included): every action that does not reach a new state counts, a collision and the
  final Done too, so an oracle scores (L − L) / L = 0 only because its Done stands in for the start. ``rep_path``
  = (P − RS) / L, P the nodes of the path walked (the start plus one per action that changed the state): only a
  move *into* an already visited state counts, collisions being CP's business. The paper's own tables agree
  better with ``rep_path`` (its baseline has REP 5.28 % and CP 12.74 %, where the appendix formula gives
  REP ≥ CP − 1/L); the tables show ``rep`` as the paper defines it.
- CP = OA / L, OA the collisions with an obstacle: by default the failed MoveAheads (``collisions="move_ahead"``,
  the paper's "collisions with obstacles"); ``collisions="any"`` counts every failed action, a LookUp at the top
  or LookDown at the bottom horizon included (this project's earlier definition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mtnav.constants import ACTIONS, DONE, MOVE_AHEAD, NUM_ACTIONS
from mtnav.contracts.plugins import episode_metrics as plugin_metrics

NEVER = -1  # first_seen / nav_best_length of an episode that never sees its target


@dataclass
class EpisodeRecord:
    """What one finished episode did, in state indices: enough to compute every metric afterwards.

    ``states`` has one entry more than ``actions``: the start, then the state after each action (a collision or
    a Done leaves it unchanged). ``best_length`` and ``nav_best_length`` come from the scene's ``dist`` table,
    which the agent never sees.
    """

    scene: str
    room_type: str
    target: str
    actions: np.ndarray
    states: np.ndarray
    collided: np.ndarray
    success: bool
    best_length: int
    first_seen: int = NEVER
    nav_best_length: int = NEVER
    reward: float = 0.0
    wall_time: float = 0.0
    episode_id: str = ""
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actions = np.asarray(self.actions, dtype=np.int64).reshape(-1)
        self.states = np.asarray(self.states, dtype=np.int64).reshape(-1)
        self.collided = np.asarray(self.collided, dtype=bool).reshape(-1)
        self.success = bool(self.success)
        self.best_length = int(self.best_length)
        self.first_seen = int(self.first_seen)
        self.nav_best_length = int(self.nav_best_length)
        self._validate()

    @property
    def length(self) -> int:
        return len(self.actions)

    def _validate(self) -> None:
        """Reject records whose metrics would be silently wrong."""
        where = f"episode {self.episode_id or '?'} ({self.scene}, {self.target})"
        n = len(self.actions)
        if n < 1:
            raise ValueError(f"{where}: an episode has at least one action")
        if len(self.states) != n + 1:
            raise ValueError(f"{where}: states must have len(actions) + 1 = {n + 1} entries, got {len(self.states)}")
        if len(self.collided) != n:
            raise ValueError(f"{where}: collided must have one entry per action ({n}), got {len(self.collided)}")
        # In Python over lists: an episode is short, and every env scores one each few steps (numpy's per-call
        # overhead on such arrays cost more than the stepping).
        actions, collided, states = self.actions.tolist(), self.collided.tolist(), self.states.tolist()
        if min(actions) < 0 or max(actions) >= NUM_ACTIONS:
            raise ValueError(f"{where}: actions must be in 0..{NUM_ACTIONS - 1}")
        if any(c and a == DONE for a, c in zip(actions, collided)):
            raise ValueError(f"{where}: a Done cannot collide")
        moved_ok = changed_ok = True
        for a, c, s0, s1 in zip(actions, collided, states, states[1:]):
            if c or a == DONE:
                moved_ok = moved_ok and s1 == s0
            else:
                changed_ok = changed_ok and s1 != s0
        if not moved_ok:
            raise ValueError(f"{where}: a collision or a Done must leave the state unchanged")
        if not changed_ok:
            raise ValueError(f"{where}: a move that did not collide must change the state")
        if self.best_length < 1:
            raise ValueError(f"{where}: best_length must be >= 1 (nodes, Done included), got {self.best_length}")
        if self.success and self.actions[-1] != DONE:
            raise ValueError(f"{where}: a successful episode ends with Done")
        if self.first_seen == NEVER:
            if self.success:
                raise ValueError(f"{where}: a successful episode has seen its target (first_seen is required)")
            if self.nav_best_length != NEVER:
                raise ValueError(f"{where}: nav_best_length given for an episode that never sees its target")
        else:
            if not 0 <= self.first_seen <= n:
                raise ValueError(f"{where}: first_seen must be in 0..{n} (an index into states), got {self.first_seen}")
            if self.nav_best_length < 1:
                raise ValueError(f"{where}: nav_best_length must be >= 1 once the target is seen")


def spl(success: bool, length: int, best_length: int) -> float:
    """Success weighted by path length, both lengths in the same unit (nodes = actions incl. Done)."""
    return float(success) * best_length / max(length, best_length)


def nsnpl(rec: EpisodeRecord) -> float:
    """SPL of the "navigate to" phase; NaN when the episode never enters it."""
    if rec.first_seen == NEVER:
        return math.nan
    return spl(rec.success, rec.length - rec.first_seen, rec.nav_best_length)


def distinct_states(rec: EpisodeRecord) -> int:
    """RS: the number of distinct states of the episode, the start included."""
    return len(set(rec.states.tolist()))


def revisits(rec: EpisodeRecord, distinct: int | None = None) -> int:
    """Actions that moved the agent into a state it had already been in (collisions and Done excluded)."""
    path_nodes = 1 + int(np.count_nonzero(~rec.collided & (rec.actions != DONE)))
    return path_nodes - (distinct_states(rec) if distinct is None else distinct)


def rep(rec: EpisodeRecord) -> float:
    """Repeated exploration probability as the appendix writes it, (L − RS) / L."""
    return (rec.length - distinct_states(rec)) / rec.length


def rep_path(rec: EpisodeRecord) -> float:
    """Repeated exploration probability over moves only, (P − RS) / L."""
    return revisits(rec) / rec.length


def obstacle_collisions(rec: EpisodeRecord, collisions: str = "move_ahead") -> int:
    """OA: failed MoveAheads (``move_ahead``) or every failed action (``any``)."""
    if collisions == "any":
        return int(np.count_nonzero(rec.collided))
    if collisions != "move_ahead":
        raise ValueError(f"collisions must be 'move_ahead' or 'any', got {collisions!r}")
    return int(np.count_nonzero(rec.collided & (rec.actions == MOVE_AHEAD)))


def cp(rec: EpisodeRecord, collisions: str = "move_ahead") -> float:
    """Collision probability, OA / L."""
    return obstacle_collisions(rec, collisions) / rec.length


BUMP_LOOP = 20  # a bump loop: this many colliding MoveAheads in a row, the agent facing the same wall


def bump_streak(rec: EpisodeRecord) -> int:
    """The longest run of consecutive MoveAheads that collided (the state unchanged throughout: one wall)."""
    best = run = 0
    for a, c in zip(rec.actions.tolist(), rec.collided.tolist()):
        run = run + 1 if (a == MOVE_AHEAD and c) else 0
        best = max(best, run)
    return best


def action_shares(rec: EpisodeRecord) -> dict[str, float]:
    """The fraction of the episode's actions that were each action, under ``share/<action>``."""
    counts = np.bincount(np.asarray(rec.actions, dtype=np.int64), minlength=NUM_ACTIONS)
    return {f"share/{name}": float(counts[i]) / rec.length for i, name in enumerate(ACTIONS)}


def episode_metrics(rec: EpisodeRecord, collisions: str = "move_ahead") -> dict:
    """Every per-episode figure, under the field's names (``success``, ``spl``, ``ep_length``, ``reward``) and ours.

    ``collisions``: the task's rule for what CP counts (see the module doc).
    """
    seen = rec.first_seen != NEVER
    distinct = distinct_states(rec)
    repeats = revisits(rec, distinct)
    hits = obstacle_collisions(rec, collisions)
    return {
        "episode_id": rec.episode_id,
        "scene": rec.scene,
        "room_type": rec.room_type,
        "target": rec.target,
        "success": float(rec.success),
        "spl": spl(rec.success, rec.length, rec.best_length),
        "ep_length": rec.length,
        "reward": float(rec.reward),
        "episode_time": float(rec.wall_time),
        "ssr": float(seen),
        "nsnpl": nsnpl(rec),
        "rep": (rec.length - distinct) / rec.length,
        "rep_path": repeats / rec.length,
        "cp": hits / rec.length,
        **action_shares(rec),
        "bump_loop": float(bump_streak(rec) >= BUMP_LOOP),
        **{m.name: float(m.compute(rec)) for m in plugin_metrics()},
        "best_length": rec.best_length,
        "first_seen": rec.first_seen,
        "nav_length": rec.length - rec.first_seen if seen else NEVER,
        "nav_best_length": rec.nav_best_length if seen else NEVER,
        "collisions": hits,
        "bump_streak": bump_streak(rec),
        "failed_actions": int(np.count_nonzero(rec.collided)),
        "revisits": repeats,
        "distinct_states": distinct,
        **rec.extra,
    }
