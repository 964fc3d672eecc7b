"""The QoS of the rig's streams (measurements, commands), one definition for every node.

Real time: reliable, keep last 1 (only the newest sample matters to a controller). Lockstep:
reliable, keep last 1000 (no step may be dropped: a reliable keep-last writer drops its oldest
sample, acknowledged or not, once its history is full, so a recorder that falls more than the
depth behind loses steps). A lockstep publisher is also transient-local:
a subscriber that matches it late - a recorder on a loaded machine, where the writer already
counts the reader but the reader has not matched the writer yet - still gets the first samples
from the writer's history. Volatile subscribers (the controllers) are compatible with it and get
no history; the recorder asks for transient-local when its publishers offer it.

In the loop (rig_common/ros/loop_host.py) the recorder and the controllers get the loop's messages
in process: its topics are for observers only, and volatile (`publisher_qos(in_loop=True)`), as
`ros2 topic echo` expects of a sensor stream (a transient-local publisher makes it replay the
history, and report the samples it cannot keep as lost).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP_DEPTH = 1000


def stream_qos(lockstep: bool) -> QoSProfile:
    """For subscriptions (and publishers in real time)."""
    return QoSProfile(
        depth=LOCKSTEP_DEPTH if lockstep else 1,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE,
    )


def with_history(qos: QoSProfile) -> QoSProfile:
    """`qos` made transient-local when it keeps more than one sample (lockstep)."""
    if qos.depth <= 1:
        return qos
    return QoSProfile(
        depth=qos.depth,
        history=qos.history,
        reliability=qos.reliability,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def publisher_qos(lockstep: bool, in_loop: bool = False) -> QoSProfile:
    """A stream's publisher: with_history(stream_qos(lockstep)), volatile in the loop."""
    qos = stream_qos(lockstep)
    return qos if in_loop else with_history(qos)
