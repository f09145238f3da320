"""All of the configuration, below every layer that reads it, torch-free:

- :mod:`~mtnav.config.options`: the option tree and ``key=value`` parsing, checked values, no interpolation;
- :mod:`~mtnav.config.model` and :mod:`~mtnav.config.model_presets`: the model's options and its presets;
- :mod:`~mtnav.config.task`: the task's rules, rewards and memories;
- :mod:`~mtnav.config.train` and :mod:`~mtnav.config.train_presets`: a training run's config (``TrainConfig``,
  with the model's and the task's) and the ``quick`` / ``paper`` presets;
- :mod:`~mtnav.config.stopping`: when a run stops (the plateau and budget rules).

The thinkings read the model config and the model composes the thinkings, so the config sits beneath both.
"""
