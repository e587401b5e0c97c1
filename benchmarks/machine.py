"""What machine a benchmark ran on, and how fast it runs Python: figures from two machines compare only through this.

The same code measured 2.8x slower on one 2-core VM than on another, both "2 cores, x86_64": the CPU
model alone does not say it. Each benchmark prints :func:`describe` beside its figures; the speed
probes are medians of tiny fixed workloads (pure-Python arithmetic and one small numpy call), the
kind of work the dashboard's update is made of.
"""

from __future__ import annotations

import os
import platform
import statistics
import timeit
from pathlib import Path

import numpy as np


def cpu_model() -> str:
    """The CPU model name from ``/proc/cpuinfo`` (the platform's processor string elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _median_us(stmt: str, setup: str, number: int, repeat: int = 15) -> float:
    times = timeit.repeat(stmt, setup=setup, number=number, repeat=repeat)
    return 1e6 * statistics.median(times) / number


def speed_probes() -> dict[str, float]:
    """Medians in microseconds: ``sum(range(1000))`` and ``numpy.convolve`` of two 3-element arrays."""
    return {
        "python_sum_range_1000_us": _median_us("sum(range(1000))", "", 2000),
        "numpy_small_call_us": _median_us("np.convolve(a, a)", "import numpy as np; a = np.ones(3)", 20000),
    }


def describe() -> dict[str, object]:
    """Machine facts and speed probes, JSON-ready."""
    return {"cpu": cpu_model(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, **speed_probes()}


def summary_line(d: dict[str, object] | None = None) -> str:
    """One line for a benchmark's output, from ``d`` (a :func:`describe` result) or a new probe."""
    d = describe() if d is None else d
    return (f"machine: {d['cpu']}, {d['cpus']} CPUs, Python {d['python']}; speed probes: "
            f"sum(range(1000)) {d['python_sum_range_1000_us']:.1f} µs, small numpy call "
            f"{d['numpy_small_call_us']:.2f} µs")
