"""What the benchmark scripts share: summary figures and the host's load.

Each script puts the checkout first on ``sys.path``, so ``from benchmarks._common import ...``
works however it is run (``python3 benchmarks/bench_x.py`` or from another script)."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Sequence

import numpy as np


def median_p95(samples: Sequence[float] | np.ndarray, scale: float = 1.0) -> tuple[float, float]:
    """Median and 95th percentile of ``samples`` times ``scale`` (1e3: s -> ms)."""
    a = np.asarray(samples, dtype=np.float64) * scale
    return float(np.median(a)), float(np.percentile(a, 95))


def load_average() -> float:
    """The 1-minute load average (NaN where the OS does not say)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def stop_process(proc: subprocess.Popen, timeout_s: float = 20.0) -> None:  # type: ignore[type-arg]
    """SIGTERM ``proc`` (a server the benchmark started) and wait; SIGKILL if it lingers."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
