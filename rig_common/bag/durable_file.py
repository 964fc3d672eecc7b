"""The bag writer's files on disk: the unbuffered, fsync'd MCAP file (whole-record writes,
truncation to whole records on failure) and atomic writes through a temporary file and a rename.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DurableFile", "write_atomically"]


def write_atomically(path: Path, text: str) -> None:
    """Write ``path`` through ``path.tmp``, fsync, rename, fsync the directory."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


# --- the file ----------------------------------------------------------------------------------


class DurableFile:
    """Unbuffered file for mcap's Writer: whole-record writes, fsync, truncation on failure."""

    def __init__(self, path: Path) -> None:
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
        self._fd: int | None = os.open(path, flags, 0o644)
        self._pos = 0
        #: End of the last write that completed: everything before it is whole MCAP records.
        self.complete_end = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:
            n = os.write(self._fd, view)  # type: ignore[arg-type]
            self._pos += n
            view = view[n:]
        self.complete_end = self._pos
        return total

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here (mcap's Writer calls this)."""

    def sync(self) -> None:
        os.fsync(self._fd)  # type: ignore[arg-type]

    def truncate_to_complete(self) -> None:
        """Cut a partly written tail, so the file ends with whole records (best effort)."""
        try:
            os.ftruncate(self._fd, self.complete_end)  # type: ignore[arg-type]
            os.lseek(self._fd, self.complete_end, os.SEEK_SET)  # type: ignore[arg-type]
            self._pos = self.complete_end
        except OSError:
            pass

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)
