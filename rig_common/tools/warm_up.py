"""Build every compiled (numba) kernel once, or load it from numba's cache, so that the caches
exist before the first node or test needs them: `python -m rig_common.tools.warm_up` (run by
scripts/setup_venv.sh). A short headless run of each experiment (Experiment.headless) touches
every compiled path its nodes take (rig_common/core/compiled_path.py); the runs share the cores."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def _run(headless: Callable[[float], Any], duration_s: float) -> None:
    headless(duration_s)


def warm_up_all(duration_s: float = 0.01) -> list[str]:
    """The module's docstring; returns the experiments run."""
    from rig_common.core.experiments import experiments

    refs: dict[str, Callable[[float], Any]] = {}
    for exp in experiments().values():  # one run per runner: several experiments share one
        if exp.headless is not None and exp.headless not in refs.values():
            refs[exp.name] = exp.headless
    with ProcessPoolExecutor(max_workers=min(len(refs), os.cpu_count() or 1)) as pool:
        for future in [pool.submit(_run, ref, duration_s) for ref in refs.values()]:
            future.result()
    return list(refs)


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    names = warm_up_all()
    print(f"compiled kernels ready ({', '.join(names)}; {time.perf_counter() - t0:.1f} s)")
