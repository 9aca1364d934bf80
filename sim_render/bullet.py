"""pybullet, imported with its build-time banner kept off the terminal.

The C module prints `pybullet build time: ...` on stderr when it is imported, which would
put a second line in front of every one-line error and in the output of every render
worker. `sim_render` imports pybullet from here: once, with stderr sent to /dev/null for
the import alone. An import that fails raises as usual.
"""

from __future__ import annotations

import os
import sys


def _import_quietly():
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _import_quietly()
