"""Configuration below every layer that reads it: the model's options (:mod:`mtnav.config.model`).

The thinkings read the model config and the model composes the thinkings, so the config sits beneath both.
"""
