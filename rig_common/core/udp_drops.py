"""Datagrams the kernel dropped on a process's UDP sockets: its receive buffer was full.

A DDS reader on UDP loses what its socket had no room for, and nothing above the socket can
tell (a keep-last writer no longer has the sample to send again). Linux counts them per socket,
in the `drops` column of /proc/<pid>/net/udp (and udp6); `ss -uampn` shows them as `d`.
"""

from __future__ import annotations

import os

INODE, DROPS = 9, 12  # columns of /proc/net/udp


def udp_drops(pid: int | str = "self") -> int | None:
    """Datagrams dropped on the UDP sockets that process `pid` holds, since they were opened;
    None where /proc cannot tell (not Linux, or the process is gone)."""
    fd_dir = f"/proc/{pid}/fd"
    try:
        names = os.listdir(fd_dir)
    except OSError:
        return None
    inodes = set()
    for name in names:
        try:
            link = os.readlink(os.path.join(fd_dir, name))
        except OSError:  # closed meanwhile
            continue
        if link.startswith("socket:["):
            inodes.add(link[len("socket:[") : -1])
    total, read_any = 0, False
    for table in ("udp", "udp6"):
        try:
            with open(f"/proc/{pid}/net/{table}") as f:
                lines = f.read().splitlines()[1:]
        except OSError:
            continue
        read_any = True
        for line in lines:
            cols = line.split()
            if len(cols) > DROPS and cols[INODE] in inodes:
                total += int(cols[DROPS])
    return total if read_any else None
