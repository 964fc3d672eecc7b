"""The one switch between the controller cores' compiled (numba) paths and their numpy
references: compiled unless RIG_NUMPY_REFERENCE is 1 (or true, yes, on) in the environment.
Every core reads it here, when a cycle is built, so a node, a headless run and a benchmark in
one environment all take the same path (and give the same numbers)."""

from __future__ import annotations

import os

REFERENCE_ENV = "RIG_NUMPY_REFERENCE"


def use_compiled() -> bool:
    return os.environ.get(REFERENCE_ENV, "").strip().lower() not in ("1", "true", "yes", "on")


def warm_up_all(duration_s: float = 0.01) -> list[str]:
    """Compile every compiled kernel once (or load it from numba's cache): a short headless run
    of each experiment (Experiment.headless), so that the caches exist before the first node
    or test needs them (scripts/setup_venv.sh). Returns the experiments run."""
    import importlib

    from rig_common.experiments import experiments

    done = []
    for exp in experiments().values():
        if not exp.headless:
            continue
        module, attr = exp.headless.split(":")
        getattr(importlib.import_module(module), attr)(duration_s)
        done.append(exp.name)
    return done


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    names = warm_up_all()
    print(f"compiled kernels ready ({', '.join(names)}; {time.perf_counter() - t0:.1f} s)")
