"""How fast the graph recorder takes messages without loss (for `rig benchmark`).

One bag_recorder process records /recorder_bench; this process publishes 7-joint JointState
bursts, one per offered rate, each message stamped (sec = burst, nanosec = sequence number); the
bag is then read back and each burst's messages counted.
"""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

from rig_common.core.launcher import NodeProcess, ProcessGraph

TOPIC = "/recorder_bench"


def recorder_rates(
    rates: Sequence[int], seconds: float, settle_s: float = 1.0
) -> Iterator[tuple[int, int, int]]:
    """(rate, sent, recorded) for each offered rate."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from rig_common.bag.reader import read_messages

    with tempfile.TemporaryDirectory(prefix="rig-recbench-") as tmp:
        bag = Path(tmp) / "bag"
        rec = NodeProcess(
            "bag_recorder",
            "rig_common.ros.recorder_node",
            overrides={"topics": [TOPIC], "output": str(bag), "depth": 1000},
        )
        graph = ProcessGraph([rec], Path(tmp) / "logs")
        rclpy.init()
        node = rclpy.create_node("recorder_bench")
        qos = QoSProfile(
            depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
        )
        pub = node.create_publisher(JointState, TOPIC, qos)
        sent: list[int] = []
        try:
            graph.start()
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            if pub.get_subscription_count() == 0:
                raise RuntimeError("the recorder did not subscribe within 20 s")
            time.sleep(settle_s)
            msg = JointState()
            msg.name = [f"joint_{i}" for i in range(1, 8)]
            msg.position = msg.velocity = msg.effort = [0.1] * 7
            for burst, rate in enumerate(rates):
                n = int(rate * seconds)
                t0 = time.perf_counter()
                for k in range(n):
                    while time.perf_counter() < t0 + k / rate:
                        pass
                    msg.header.stamp.sec, msg.header.stamp.nanosec = burst, k
                    pub.publish(msg)
                sent.append(n)
                time.sleep(settle_s)
        finally:
            graph.request_stop("done")
            graph.run(timeout_s=30.0)
            node.destroy_node()
            rclpy.try_shutdown()
        from rig_common.bag.msgdefs import deserialize

        counts: Counter[int] = Counter()
        for _t, msgtype, _log, _pub, data in read_messages(bag, topics=[TOPIC]):
            counts[deserialize(data, msgtype).header.stamp.sec] += 1
        for burst, rate in enumerate(rates):
            yield rate, sent[burst], counts[burst]
