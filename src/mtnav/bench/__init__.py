"""Benchmarks, all in one place: ``mtnav bench data | env | model | train`` (:mod:`mtnav.bench.cli`).

Each measures speed or memory side by side in one run and prints readable figures, then one JSON line. They sit
above every layer they measure (and may use :mod:`mtnav.testing`'s datasets), so no layer imports them.
"""
