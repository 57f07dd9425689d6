"""Garbage collection in umevo's long-running processes (coordinator, server, workers).

CPython's cyclic collector re-examines every tracked object at each full collection. In these
processes most objects are the imported world (SQLAlchemy, pydantic, RQ, numba's compiled
kernels): in the coordinator of `benchmarks/service_overhead.py`, one full collection took
56 ms, and it falls wherever allocation triggers it, often between two generations while
every worker waits for the next job. `freeze_startup_heap` collects once and moves what
survived start-up into the permanent generation, which collections never scan; whatever is
made later is collected as usual.
"""

from __future__ import annotations

import gc


def freeze_startup_heap() -> int:
    """Collect, then exempt every surviving object from later collections; call once, when
    the process has imported and built what it keeps for its lifetime. Returns how many
    objects were frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
