"""The one switch between the controller cores' compiled (numba) paths and their numpy
references: compiled unless RIG_NUMPY_REFERENCE is 1 (or true, yes, on) in the environment.
Every core reads it here, when a cycle is built, so a node, a headless run and a benchmark in
one environment all take the same path (and give the same numbers)."""

from __future__ import annotations

import os

REFERENCE_ENV = "RIG_NUMPY_REFERENCE"


def use_compiled() -> bool:
    return os.environ.get(REFERENCE_ENV, "").strip().lower() not in ("1", "true", "yes", "on")


LOOP_KERNEL_ENV = "RIG_LOOP_KERNEL"


def use_loop_kernel() -> bool:
    """Whether an in-loop lockstep host runs its ticks through a controller's compiled loop
    (a spec's `loop_kernel`), where one offers it: unless RIG_LOOP_KERNEL is 0 (or false, no,
    off), or the compiled path is off. The Python tick is its reference."""
    off = os.environ.get(LOOP_KERNEL_ENV, "").strip().lower() in ("0", "false", "no", "off")
    return use_compiled() and not off
