"""The task's one transition rule, on arrays: what an action does to a state.

Every consumer steps through this function — the single env, the vector env and the evaluation recorder — so the
protocol (peers.md §2) lives in one place: Done never moves and succeeds when a goal instance is visible from the
state; a move follows the state graph's successor table (``succ[s, a]``, −1 where the move is not an edge) and,
where there is no edge, fails and leaves the state unchanged (the field's collision signal). Inputs may be numpy
arrays of any common shape or plain integers (the single env's hot path); outputs follow numpy's broadcasting.
"""

from __future__ import annotations

import numpy as np

from mtnav.constants import DONE, NUM_MOVES


def transition(succ: np.ndarray, class_visible: np.ndarray, states, actions, targets):
    """``(next_states, failed, success)`` of ``actions`` taken in ``states`` while looking for ``targets``.

    ``succ`` ``(S, 5)`` successor states of the five moves (−1: no edge); ``class_visible`` ``(S, 22)``.
    ``failed``: a move with no edge (the state stays); ``success``: a Done from a state that sees the target.
    """
    is_done = np.equal(actions, DONE)  # numpy booleans also for plain ints (where ~True would be -2)
    nxt = succ[states, np.minimum(actions, NUM_MOVES - 1)]
    failed = np.logical_not(is_done) & (nxt < 0)
    next_states = np.where(is_done | failed, states, nxt)
    success = is_done & class_visible[states, targets]
    return next_states, failed, success
