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
