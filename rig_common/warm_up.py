"""Build every compiled (numba) kernel once, or load it from numba's cache, so that the caches
exist before the first node or test needs them: `python -m rig_common.warm_up` (run by
scripts/setup_venv.sh). A short headless run of each experiment (Experiment.headless) touches
every compiled path its nodes take (rig_common/compiled_path.py)."""

from __future__ import annotations


def warm_up_all(duration_s: float = 0.01) -> list[str]:
    """The module's docstring; returns the experiments run."""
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
