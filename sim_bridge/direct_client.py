"""A headless PyBullet client that keeps stdout clean.

`pybullet_utils.bullet_client.BulletClient` always passes `options` to `pybullet.connect`, and
pybullet prints "argv[0]=" to stdout (from C) for any options string, the default empty one too:
a stray line in every headless run, sweep and benchmark. This client connects without it.
"""

from __future__ import annotations

import os

import pybullet as p
from pybullet_utils.bullet_client import BulletClient


class DirectClient(BulletClient):
    """`BulletClient(connection_mode=pybullet.DIRECT)`, connected without `options`."""

    def __init__(self) -> None:  # replaces BulletClient.__init__, setting the same state
        self._shapes: dict = {}
        self._pid = os.getpid()
        self._client = p.connect(p.DIRECT)
