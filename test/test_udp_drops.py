"""rig_common.core.udp_drops against the kernel: a socket whose receive buffer overflows."""

from __future__ import annotations

import os
import socket
import sys

import pytest

from rig_common.core.udp_drops import udp_drops

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def test_the_datagrams_a_full_receive_buffer_dropped_are_counted():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # room for a few datagrams
        rx.bind(("127.0.0.1", 0))
        rx.setblocking(False)
        before = udp_drops()
        assert before is not None
        sent = 500
        for _ in range(sent):
            tx.sendto(b"x" * 300, rx.getsockname())
        received = 0
        while True:
            try:
                rx.recv(2048)
            except BlockingIOError:
                break
            received += 1
        assert 0 < received < sent
        assert udp_drops() - before == sent - received
        assert udp_drops(os.getpid()) == udp_drops()
    finally:
        rx.close()
        tx.close()


def test_a_process_that_is_gone_gives_none():
    assert udp_drops(2**22 + 12345) is None
