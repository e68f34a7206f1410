"""Reference factories for the studies' fault tests (``RunSpec.reference =
"study_faults:kill_worker"``): stand-ins for a segfault, the OOM killer, and runs that hang."""

import os
import signal
import time
from pathlib import Path

from pcc_pin.control.trajectories import posture_reference


def kill_worker(arm):
    """SIGKILL the process building this run, every time (a poison run)."""
    os.kill(os.getpid(), signal.SIGKILL)


def kill_worker_once(arm):
    """SIGKILL the process the first time (``$PCC_STUDIES_MARKER`` absent: created), then
    behave as the posture reference (24)."""
    marker = Path(os.environ["PCC_STUDIES_MARKER"])
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)  # atomic: one killer
    except FileExistsError:
        n, coordinates = arm.n_segments, arm.coordinates
        return lambda t: posture_reference(t, n, coordinates)
    os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)


def spin(arm):
    """Hang in a Python loop (a reference that never returns)."""
    while True:
        pass


def sleep(arm):
    """Hang outside Python: one blocking call of an hour (a stuck compiled kernel)."""
    time.sleep(3600)
