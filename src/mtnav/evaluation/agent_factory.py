"""``make_agent(spec)``: an agent from its name (``random``, ``oracle``) or a checkpoint file.

Apart from :mod:`mtnav.evaluation.agents`, which the checkpoint loaders import for the agent protocol, so that
neither imports the other.
"""

from __future__ import annotations

from mtnav.evaluation.agents import BUILTIN_AGENTS, Agent, AgentContext


def make_agent(spec: str, ctx: AgentContext) -> Agent:
    """``random``, ``oracle``, or a checkpoint path (see :mod:`mtnav.evaluation.checkpoints`)."""
    if spec in BUILTIN_AGENTS:
        return BUILTIN_AGENTS[spec](ctx)
    from mtnav.evaluation.checkpoints import load_checkpoint_agent  # torch only when a checkpoint is asked for

    return load_checkpoint_agent(spec, ctx)



__all__ = ["make_agent"]
