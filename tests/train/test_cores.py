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


def _fake_proc(root, processes, busy=1000):
    """A /proc of ``processes``: pid -> (ppid, comm, cmdline, utime, stime, cutime, cstime)."""
    (root / "stat").write_text(f"cpu  {busy} 0 0 5000 0 0 0 0 0 0\ncpu0 ...\n")
    for pid, (ppid, comm, cmdline, *ticks) in processes.items():
        d = root / str(pid)
        d.mkdir()
        fields = ["S", str(ppid), *["0"] * 9, *map(str, ticks)] + ["0"] * 30
        (d / "stat").write_text(f"{pid} ({comm}) {' '.join(fields)}\n")
        (d / "cmdline").write_bytes("\0".join(cmdline.split()).encode() + b"\0")
    return root


def test_the_compilers_this_process_runs_count_as_its_own_use_and_other_children_do_not(tmp_path):
    sidecar = "/venv/bin/python /venv/lib/torch/_inductor/compile_worker/__main__.py --workers=2 --parent=100"
    proc = _fake_proc(tmp_path, {
        100: (1, "python", "python -m mtnav.cli.main train quick", 5, 1, 2, 0),  # this trainer: 8
        101: (100, "python", sidecar, 4, 1, 3, 2),  # Inductor's compile sidecar: 10
        102: (101, "python", sidecar, 15, 5, 0, 0),  # one of its pool workers (forked: same command line): 20
        103: (102, "cc1plus", "/usr/lib/gcc/x86_64-linux-gnu/12/cc1plus -O3 k.cpp", 7, 0, 0, 0),  # 7
        104: (100, "g++-12", "g++-12 -shared -O3 wrapper.cpp", 2, 1, 0, 0),  # a compiler it runs itself: 3
        105: (100, "python", "python -c spin", 50, 0, 0, 0),  # a hog it started: another user
        200: (1, "g++", "g++ y.cpp", 99, 0, 0, 0),  # somebody else's compiler
    })
    busy, own = cpu_ticks(proc, pid=100)
    assert busy == 1000
    assert own == 8 + 10 + 20 + 7 + 3  # not the hog's 50, not pid 200's 99


def _busy_child(script, cpu_s):
    """A child that burns ``cpu_s`` of CPU, says so, and then sleeps; its ticks spent."""
    import subprocess
    import sys

    code = (f"import time\nwhile time.process_time() < {cpu_s}: pass\nprint('done', flush=True)\ntime.sleep(60)\n")
    script.parent.mkdir(parents=True, exist_ok=True)
    script.write_text(code)
    return subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)


def test_a_real_compile_worker_child_is_counted_as_this_process_and_a_plain_child_is_not(tmp_path):
    if cpu_ticks() is None:
        return  # not Linux
    from pathlib import Path

    for script, counted in ((tmp_path / "torch" / "_inductor" / "compile_worker" / "__main__.py", True),
                            (tmp_path / "hog.py", False)):
        before = cpu_ticks()
        child = _busy_child(script, 0.5)
        try:
            assert child.stdout.readline().strip() == "done"
            after = cpu_ticks()
            f = Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[1].split()
            child_ticks = int(f[11]) + int(f[12])
        finally:
            child.kill()
            child.wait()
        assert child_ticks >= 0.4 * HZ
        own = after[1] - before[1]
        assert (own >= child_ticks) if counted else (own < child_ticks), (script.name, own, child_ticks)
