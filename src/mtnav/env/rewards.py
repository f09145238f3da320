"""The base reward R_B and the meta-ability reward R_MA = R_s + R_n + R_e + R_o (the paper's section 4.6).

R_B: ``step`` (−0.01) every step, plus ``move_ahead`` (+0.01) for a MoveAhead, and ``success`` (+5.0) for a
successful Done, which *replaces* the step reward (the field's convention). The MoveAhead bonus is paid "if the agent
outputs MoveAhead" (the paper), so also when the move collides (``move_ahead_on_collision=True``, the default);
``move_ahead_on_collision=False`` pays it only for a move that succeeds (this project's earlier default: bumping
into a wall then costs −0.01 instead of 0).

R_MA, from the transition (s_t, a_t, s_{t+1}):

- R_s ``search`` (+0.01): the target is "correctly identified in the field of view" at s_{t+1}: its best
  detection's confidence exceeds the seen threshold *and* an instance of it is visible from s_{t+1} (AI2-THOR's
  visibility, the only ground truth the offline format has), so a false positive does not pay
  (``search_reward="correct"``, the default); ``search_reward="detected"`` pays any detection above the threshold;
- R_n ``navigation`` (+0.01): the target was already located (seen at or before s_t) and a_t decreased the
  shortest-path distance to it (in steps, from the scene's ``dist`` table; never towards an unreachable state);
- R_e ``exploration`` (−0.01): a_t moved the agent into a state already visited in this episode (a collision or a
  Done does not move it, so it is never a repetition);
- R_o ``obstacle`` (−0.01): a_t collided with an obstacle. Which failed actions count is the task's
  ``collisions`` option (:class:`~mtnav.config.task.TaskConfig`): a failed MoveAhead (the paper's "collides with an
  obstacle", the default), or any failed move, a LookUp at the top or LookDown at the bottom horizon included.

The terms apply to every step, the final Done included (a Done neither moves nor collides, so only R_s can pay
then: a successful Done that sees the target earns 5.0 + 0.01 while the schedule is on).

R_MA is added only while the schedule is on: during the first ``meta_ability_episodes`` (the paper's C, 0.2M)
training episodes; ``None`` keeps it on always and 0 turns it off. Any term can be set to 0 to ablate it.

The functions use only arithmetic and comparison operators, so they take Python scalars (the single env's hot
path) and numpy arrays (the vector env) alike and give the same numbers.
"""

from __future__ import annotations

from mtnav.constants import MOVE_AHEAD
from mtnav.contracts.plugins import Transition, reward_term
from mtnav.config.task import RewardConfig

def base_reward(cfg: RewardConfig, action, hit, success):
    """R_B of one transition (or a batch): step penalty, MoveAhead bonus, success replacing both.

    ``hit``: the action collided with an obstacle (for a MoveAhead, under either ``collisions`` rule, the same as
    "the move failed").
    """
    bonus = (action == MOVE_AHEAD) & (cfg.move_ahead_on_collision | (hit == 0))
    r = cfg.step + cfg.move_ahead * bonus
    return r + success * (cfg.success - r)


def meta_ability_terms(cfg: RewardConfig, hit, revisit, detected, visible, located, dist_before, dist_after):
    """(R_s, R_n, R_e, R_o) of one transition (or a batch); ``dist_*`` in steps or nodes, −1 = unreachable.

    ``detected``: the target's detection at s_{t+1} is above the seen threshold; ``visible``: an instance of the
    target is visible from s_{t+1} (the ground truth that makes a detection correct).
    """
    identified = detected & (visible | (cfg.search_reward == "detected"))
    closer = located & (dist_after < dist_before) & (dist_after >= 1)
    return (cfg.search * identified, cfg.navigation * closer, cfg.exploration * revisit, cfg.obstacle * hit)


def total_reward(cfg: RewardConfig, meta_active, action, hit, success, revisit, detected, visible, located,
                 dist_before, dist_after):
    """R_B, plus R_MA where ``meta_active``."""
    r = base_reward(cfg, action, hit, success)
    s, n, e, o = meta_ability_terms(cfg, hit, revisit, detected, visible, located, dist_before, dist_after)
    meta = s + n + e + o
    if cfg.extra:  # plug-in thinkings' terms (mtnav.contracts.plugins)
        t = Transition(action, hit, success, revisit, detected, visible, located, dist_before, dist_after)
        for name, weight in cfg.extra:
            meta = meta + weight * reward_term(name).pays(t)
    return r + meta_active * meta
