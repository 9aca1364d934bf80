"""How many CPU cores this process may use (the one count behind every default worker number), and what
every worker process does first."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

CGROUP_CPU_MAX = Path("/sys/fs/cgroup/cpu.max")
"""cgroup v2 CPU quota ("QUOTA PERIOD" or "max PERIOD"), where containers cap the cores."""


def available_cores() -> int:
    """CPU cores this process may use: its affinity set, capped by a cgroup CPU quota (containers); at least 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        quota, period = CGROUP_CPU_MAX.read_text().split()[:2]
        if quota != "max":
            cores = min(cores, max(1, int(int(quota) / int(period))))
    except (OSError, ValueError):
        pass
    return max(1, cores)


PR_SET_PDEATHSIG = 1
"""Linux prctl option: the signal the kernel sends this process when its parent dies."""


def worker_process_init() -> None:
    """What a worker process does first: leave Ctrl-C to the parent (which stops the pool and says
    "interrupted" once, instead of each worker printing a traceback), die with the parent, and run
    OpenCV on one thread (the workers are the parallelism)."""
    import cv2

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    cv2.setNumThreads(1)


def die_with_parent() -> None:
    """Have the kernel stop this process (SIGTERM) when its parent dies (Linux; elsewhere nothing).

    A parent killed with SIGKILL cannot stop its pool: without this, its workers would finish the
    task in hand (seconds to minutes of a core) and then fail on the closed pipe. A multiprocessing
    worker whose parent died before this call exits at once (a `RenderPool` worker, started with
    `subprocess`, ends when its socket closes).

    The kernel sends the signal when the *thread* that started the worker ends, so a pool must be
    started from a thread that outlives it (ledcomm starts every pool from the main thread).
    """
    import ctypes
    import multiprocessing

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
            return
    except (OSError, AttributeError):  # a libc without prctl
        return
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:
        os._exit(1)
