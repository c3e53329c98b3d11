"""Timing helpers shared by the benchmark modules."""

from __future__ import annotations

import platform
import time
from typing import Callable

import torch


def median_time_s(fn: Callable[[], object], repeat: int = 200, warmup: int = 5) -> float:
    """Median wall time of one call of ``fn`` over ``repeat`` calls, seconds."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    samples.sort()
    return samples[len(samples) // 2]


def machine_description() -> str:
    """CPU model, core count, Python and torch thread count, for stating with every figure."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import os

    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"torch {torch.__version__} ({torch.get_num_threads()} threads)"
    )
