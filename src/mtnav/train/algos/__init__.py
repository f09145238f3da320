"""The batched trainer's two updates, each one function of the rollout: ``a2c.update`` and ``ppo.update``.

Both read a :class:`~mtnav.train.algos.base.Rollout` (the storage, and for A2C in one process the rollout's own
forward passes) and a :class:`~mtnav.train.algos.base.Learner` (how to replay stored observations and take one
optimizer step), and return the update's metrics. The trainer (``train/batched.py``) picks one by ``trainer=``.
"""

from mtnav.train.algos import a2c, ppo
from mtnav.train.algos.base import Learner, Rollout

UPDATES = {"a2c": a2c.update, "ppo": ppo.update}

__all__ = ["Learner", "Rollout", "UPDATES", "a2c", "ppo"]
