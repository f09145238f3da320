"""Fixtures for tests, examples and benchmarks, kept apart from the product code.

- :mod:`~mtnav.testing.datasets`: the 4-scene dataset built from the real iTHOR layouts (``build_test_dataset``),
  which the test suite and ``mtnav bench`` use;
- :mod:`~mtnav.testing.toy`: a hand-made corridor scene whose every number can be worked out on paper;
- :mod:`~mtnav.testing.standin_controller`: a stand-in for AI2-THOR's ``Controller`` that answers from a scene, so
  the ``live`` source runs without the Unity simulator.

Nothing in the product imports this package except the benchmarks' small dataset.
"""
