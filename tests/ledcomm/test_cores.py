"""Tests of ledcomm/cores.py: the core count follows the affinity set and a cgroup CPU quota."""

import os

import ledcomm.cores as cores


class TestAvailableCores:
    def test_within_the_machine(self):
        assert 1 <= cores.available_cores() <= (os.cpu_count() or 1)

    def test_cgroup_quota_caps_it(self, tmp_path, monkeypatch):
        quota = tmp_path / "cpu.max"
        monkeypatch.setattr(cores, "CGROUP_CPU_MAX", quota)
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(16)))
        quota.write_text("300000 100000\n")
        assert cores.available_cores() == 3
        quota.write_text("50000 100000\n")  # half a core still runs one process
        assert cores.available_cores() == 1
        quota.write_text("max 100000\n")
        assert cores.available_cores() == 16
        quota.unlink()
        assert cores.available_cores() == 16


def test_pool_workers_leave_ctrl_c_to_the_parent():
    import multiprocessing
    import signal

    from ledcomm.cores import worker_process_init

    with multiprocessing.get_context("spawn").Pool(1, initializer=worker_process_init) as pool:
        # a worker ignores SIGINT, so it prints no KeyboardInterrupt traceback of its own
        assert pool.apply(signal.getsignal, (signal.SIGINT,)) == signal.SIG_IGN


PARENT = """
import multiprocessing, sys, time
from ledcomm.cores import worker_process_init

if __name__ == "__main__":
    with multiprocessing.get_context("spawn").Pool(2, initializer=worker_process_init) as pool:
        pool.map_async(time.sleep, [60, 60])
        time.sleep(1.5)
        print(" ".join(str(p.pid) for p in multiprocessing.active_children() if "Pool" in p.name), flush=True)
        time.sleep(60)
"""


def test_pool_workers_die_with_a_killed_parent(tmp_path):
    """A parent killed with SIGKILL cannot stop its pool: its workers, busy for a minute, stop within seconds."""
    import select
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert select.select([parent.stdout], [], [], 120)[0], "the parent never named its workers"
        workers = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(pid) for pid in workers)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(pid) for pid in workers)
    finally:
        parent.kill()


def _alive(pid: int) -> bool:
    """Whether process `pid` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
