"""Job functions that kill their own worker process, for the executor tests (local
pool and Dask): a worker's death must cost only a retry of its job, or be reported."""

from __future__ import annotations

import os
import signal
from pathlib import Path


def kill_own_worker_once(job: tuple[str, int]) -> int:
    """Job ``(marker_dir, x)``: the first call with x == 2 kills its own process
    (leaving the file ``marker_dir/killed-2``); every other call returns x squared."""
    marker_dir, x = job
    marker = Path(marker_dir) / f"killed-{x}"
    if x == 2 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def always_kill_own_worker(x: int) -> int:
    """Job x: x == 2 kills its process every time; others return x squared."""
    if x == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x
