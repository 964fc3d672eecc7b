"""Progress bars for long offline jobs (tqdm on stderr; silent when stderr is not a terminal)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def _disable() -> bool | None:
    # RIG_PROGRESS=1 forces bars on (e.g. in a captured log), 0 off; default: only on a tty.
    flag = os.environ.get("RIG_PROGRESS")
    if flag is None:
        return None  # tqdm: disable when not a tty
    return flag == "0"


def progress(
    items: Iterable[T], desc: str, total: int | None = None, unit: str = "it"
) -> Iterator[T]:
    """`items` wrapped in a progress bar (plain iteration if tqdm is missing)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        yield from items
        return
    yield from tqdm(
        items, desc=desc, total=total, unit=unit, file=sys.stderr, disable=_disable(), leave=False
    )


def bar(desc: str, total: int | None, unit: str = "it") -> Any:
    """A manual bar (`.update(n)`, `.close()`), for jobs that are not one loop."""
    from tqdm import tqdm

    return tqdm(desc=desc, total=total, unit=unit, file=sys.stderr, disable=_disable(), leave=False)
