"""How many threads the numeric libraries get: one per process, parallelism by processes.

The learned predictors are small networks (20 to 64 hidden units) on batches of a few
thousand windows. Measured on the project's 2-core machines, their training gives the
same weights, bit for bit, on one torch thread as on two, and one thread is 3 to 5 times
faster as soon as another process is busy: torch's OpenMP workers wait on each other at
every small operation, and a busy core makes every such wait long. So every training
run and every sweep unit holds torch and numpy's BLAS (OpenBLAS, MKL, OpenMP: whatever
threadpoolctl finds) to one thread, and the cores are used by running processes side by
side (one per model in the sweep's training, one per unit in its cells). See DESIGN.md
("Threads").
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["one_thread", "usable_cores"]


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Run the body with torch and every BLAS/OpenMP pool held to one thread; the
    previous settings are restored after it."""
    import torch
    from threadpoolctl import threadpool_limits

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        torch.set_num_threads(threads)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. under ``taskset``),
    else the machine's count."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1
