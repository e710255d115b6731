"""How the compiled core's OpenMP threads run: their count, and how they wait.

``threads = "auto"`` takes the cores that are free now: those of this process's CPU set
whose load, sampled over a short interval, is below half. The OpenMP wait policy is
passive unless the user set one (``OMP_WAIT_POLICY``, ``GOMP_SPINCOUNT``): a thread that
waits at a barrier sleeps instead of spinning, so that beside a CPU-bound process it does
not burn the time slice its partner needs (docs/performance.md, "Threads beside a busy
process": 2 threads took 3.6x the time of 1 with the default spinning, 1.1x passive).
"""

from __future__ import annotations

import numbers
import os
from typing import Any

from ..errors import ParameterError

#: A core counts as free below this share of its time busy (the sampled interval).
FREE_BELOW = 0.5
#: The sampling interval of "auto", s.
SAMPLE_SECONDS = 0.2


def set_wait_policy() -> None:
    """Make OpenMP threads wait passively unless the user chose a policy. It must run
    before the OpenMP runtime starts, which reads its settings once: before the compiled
    core is first imported."""
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"


def _cpu_set() -> list[int]:
    """The cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except AttributeError:
        return list(range(os.cpu_count() or 1))


def usable_cores() -> int:
    """How many cores this process may run on."""
    return len(_cpu_set())


def free_cores(sample_seconds: float = SAMPLE_SECONDS) -> int:
    """The cores of this process's CPU set that are free now (at least 1)."""
    import psutil

    busy = psutil.cpu_percent(interval=sample_seconds, percpu=True)
    return max(1, sum(1 for c in _cpu_set() if c < len(busy) and busy[c] < 100.0 * FREE_BELOW))


def resolve_threads(threads: Any) -> int:
    """An OpenMP thread count: an integer >= 1, or ``"auto"`` for :func:`free_cores`.

    Raises
    ------
    ParameterError
        For anything else, naming the allowed values.
    """
    if threads == "auto" and isinstance(threads, str):
        return free_cores()
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1:
        raise ParameterError(f'threads must be an integer >= 1 or "auto", got {threads!r}')
    return int(threads)
