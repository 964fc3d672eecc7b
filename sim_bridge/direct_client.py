"""A headless PyBullet client that keeps stdout clean.

`pybullet_utils.bullet_client.BulletClient` always passes `options` to `pybullet.connect`, and
pybullet prints "argv[0]=" to stdout (from C) for any options string, the default empty one too:
a stray line in every headless run, sweep and benchmark. This client connects without it.

BulletClient also builds a new `functools.partial` on every attribute access (about 1 us a
call); this one keeps each bound function after its first use. The simulators' per-step calls
bypass the wrapper altogether (pybullet's functions with physicsClientId=client_id).
"""

from __future__ import annotations

import functools
import os

import pybullet as p
from pybullet_utils.bullet_client import BulletClient


class DirectClient(BulletClient):
    """`BulletClient(connection_mode=pybullet.DIRECT)`, connected without `options`."""

    def __init__(self) -> None:  # replaces BulletClient.__init__, setting the same state
        self._shapes: dict = {}
        self._pid = os.getpid()
        self._client = p.connect(p.DIRECT)

    @property
    def client_id(self) -> int:
        """The physicsClientId of this connection (-1 once disconnected)."""
        return self._client

    def __getattr__(self, name: str):
        attribute = getattr(p, name)
        if not isinstance(attribute, type(p.connect)):  # constants, not pybullet's functions
            return attribute
        bound = functools.partial(attribute, physicsClientId=self._client)
        if name == "disconnect":  # as BulletClient: the client is gone after it; and the kept
            self._client = -1  # functions with it (its id may be handed to a new connection)
            for kept in [k for k, v in self.__dict__.items() if isinstance(v, functools.partial)]:
                del self.__dict__[kept]
        elif self._client >= 0:
            self.__dict__[name] = bound  # later look-ups find it without __getattr__
        return bound
