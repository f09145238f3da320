"""Thread counts from the cores other processes leave free, on readings made up by hand."""

from __future__ import annotations

import os

from mtnav.cores import ThreadGovernor, cpu_ticks, free_cores, others_busy, threads_for

HZ = os.sysconf("SC_CLK_TCK")


def test_others_busy_subtracts_this_process():
    # over 2 s all cores were busy for 3 core-seconds, this process for 1: others kept 1 core busy
    assert others_busy((0, 0), (3 * HZ, 1 * HZ), 2.0) == 0.5 * 2  # 2 core-seconds / 2 s = 1 core


def test_threads_for_rounds_and_keeps_one():
    assert threads_for(2, 0.0) == 2
    assert threads_for(2, 0.4) == 2  # a light load leaves both
    assert threads_for(2, 1.0) == 1
    assert threads_for(2, 3.0) == 1  # never 0
    assert threads_for(16, 4.2) == 12


def test_governor_adapts_after_each_interval():
    readings = iter([(0, 0), (1 * HZ, 1 * HZ), (3 * HZ, 2 * HZ), (4 * HZ, 3 * HZ)])
    clock = iter([0.0, 1.0, 2.0, 3.0, 3.5])
    calls = []
    g = ThreadGovernor(calls.append, 2, interval_s=1.0, read=lambda: next(readings), clock=lambda: next(clock))
    assert g.tick() == 2  # t=1: only this process was busy
    assert g.tick() == 1 and calls == [1]  # t=2: another process held a whole core
    assert g.tick() == 2 and calls == [1, 2]  # t=3: it is gone again
    assert g.tick() == 2  # t=3.5: inside the interval, nothing re-read


def test_real_readings_are_sane():
    ticks = cpu_ticks()
    if ticks is None:  # not Linux
        assert free_cores(0.01, cores=3) == 3
        return
    assert ticks[0] >= 0 and ticks[1] >= 0
    assert 1 <= free_cores(0.05) <= len(os.sched_getaffinity(0))
