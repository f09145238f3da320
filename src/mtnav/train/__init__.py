"""Training: the batched synchronous trainer (A2C / PPO, optionally on torch.distributed) and the A3C trainer.

Public API::

    TrainConfig, train_config, TRAIN_PRESETS     # typed config, presets `paper` and `quick` (config.py; no torch)
    mtnav.train.run.train(cfg, run_dir=None, resume=False)   # run a config with the trainer it names
    mtnav.train.batched.BatchedTrainer, mtnav.train.a3c.A3CTrainer   # the trainers
    mtnav.train.envs.reward_config(model_cfg)    # the env reward a model is trained with
"""

from mtnav.config.train import TrainConfig, TrainConfigError
from mtnav.config.train_presets import TRAIN_PRESETS, train_config

__all__ = ["TRAIN_PRESETS", "TrainConfig", "TrainConfigError", "train_config"]
