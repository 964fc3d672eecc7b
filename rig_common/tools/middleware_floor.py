"""The middleware's own cost of a lockstep step between processes: the floor that the per-process
hosting is read against (rig_common/tools/benchmark.py, section 2).

The per-process graph's messages with nothing else: each step, a "bridge" (this process)
publishes a sensor_msgs/JointState (the arm's joints, positions, velocities, efforts), a
geometry_msgs/PoseStamped and a /clock, with the graph's lockstep QoS; an "echo" process answers
each step, once it has that step's joint state and pose, with a std_msgs/Float64MultiArray; the
next step waits for the answer. Optionally a third process subscribes to all of it, as the
recorder does. The figure is steps per wall second, read as real time at 1 kHz.

    python -m rig_common.tools.middleware_floor [--steps N] [--joints N] [--listener]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Any

CONTROL_RATE_HZ = 1000.0
_TOPICS = ("/floor/joint_states", "/floor/pose", "/floor/command")


def _qos(publisher: bool) -> Any:
    from rig_common.ros.qos import stream_qos, with_history

    qos = stream_qos(True)
    return with_history(qos) if publisher else qos


def _echo(joints: int, listener: bool) -> None:
    """A child: answer each step (echo), or only take everything (listener)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from rig_common.ros.ros_node import make_executor

    rclpy.init()
    node = rclpy.create_node("floor_listener" if listener else "floor_echo")
    seen: dict[str, int] = {}
    cmd = Float64MultiArray()
    cmd.data = [0.0] * joints
    pub = None if listener else node.create_publisher(Float64MultiArray, _TOPICS[2], _qos(True))

    def on(topic: str):
        def take(msg: Any) -> None:
            if listener:
                return
            seen[topic] = msg.header.stamp.nanosec
            if seen.get(_TOPICS[0]) == seen.get(_TOPICS[1]):
                pub.publish(cmd)

        return take

    node.create_subscription(JointState, _TOPICS[0], on(_TOPICS[0]), _qos(False))
    node.create_subscription(PoseStamped, _TOPICS[1], on(_TOPICS[1]), _qos(False))
    node.create_subscription(Clock, "/clock", lambda _: None, _qos(False))
    if listener:
        node.create_subscription(Float64MultiArray, _TOPICS[2], lambda _: None, _qos(False))
    executor = make_executor()
    executor.add_node(node)
    deadline = time.monotonic() + 120.0
    while rclpy.ok() and time.monotonic() < deadline:  # until the parent kills it
        executor.spin_once(timeout_sec=0.1)


def middleware_floor(
    steps: int = 3000,
    joints: int = 2,
    listener: bool = False,
    serialized: bool = False,
    clock: bool = True,
) -> dict[str, float]:
    """Steps per second of the bare round trip (module docstring), after 200 unmeasured.
    serialized: publish the CDR bytes (rclpy skips converting the message); clock: a /clock
    message each step."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from rig_common.ros.ros_node import make_executor, set_stamp

    children = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "rig_common.tools.middleware_floor",
                "--role",
                role,
                "--joints",
                str(joints),
            ],
        )
        for role in (["echo"] + (["listener"] if listener else []))
    ]
    rclpy.init()
    try:
        node = rclpy.create_node("floor_bridge")
        answered = [0]
        node.create_subscription(
            Float64MultiArray,
            _TOPICS[2],
            lambda _: answered.__setitem__(0, answered[0] + 1),
            _qos(False),
        )
        pub_js = node.create_publisher(JointState, _TOPICS[0], _qos(True))
        pub_pose = node.create_publisher(PoseStamped, _TOPICS[1], _qos(True))
        pub_clock = node.create_publisher(Clock, "/clock", 10)
        executor = make_executor()
        executor.add_node(node)
        want = 1 + listener
        deadline = time.monotonic() + 30.0
        while (
            pub_js.get_subscription_count() < want or pub_pose.get_subscription_count() < want
        ) or node.count_publishers(_TOPICS[2]) < 1:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("middleware floor: the echo process never connected")
        time.sleep(0.5)  # discovery settles
        js, pose, clock_msg = JointState(), PoseStamped(), Clock()
        js.name = [f"joint_{k + 1}" for k in range(joints)]
        js.position = js.velocity = js.effort = [0.0] * joints

        from rclpy.serialization import serialize_message

        def step(k: int) -> None:
            ns = (k + 1) * 1_000_000
            for stamp in (js.header.stamp, pose.header.stamp, clock_msg.clock):
                set_stamp(stamp, ns)
            if clock:
                pub_clock.publish(clock_msg)
            if serialized:  # (the serialization here stands in for an encoder's few us)
                pub_pose.publish(serialize_message(pose))
                pub_js.publish(serialize_message(js))
            else:
                pub_pose.publish(pose)
                pub_js.publish(js)
            target = answered[0] + 1
            limit = time.monotonic() + 5.0
            while answered[0] < target:
                executor.spin_once(timeout_sec=0.01)
                if time.monotonic() > limit:
                    raise RuntimeError(f"middleware floor: no answer to step {k}")

        for k in range(200):
            step(k)
        t0 = time.perf_counter()
        for k in range(200, 200 + steps):
            step(k)
        wall = time.perf_counter() - t0
    finally:
        rclpy.try_shutdown()
        for child in children:
            child.kill()
            child.wait()
    per_step_us = wall / steps * 1e6
    return {
        "round_trip_us": per_step_us,
        "real_time_factor": 1e6 / CONTROL_RATE_HZ / per_step_us,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--role", choices=("bridge", "echo", "listener"), default="bridge")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--joints", type=int, default=2)
    ap.add_argument("--listener", action="store_true", help="a third process takes everything")
    ap.add_argument("--serialized", action="store_true", help="publish CDR bytes")
    ap.add_argument("--no-clock", dest="clock", action="store_false", help="no /clock per step")
    args = ap.parse_args(argv)
    if args.role != "bridge":
        _echo(args.joints, args.role == "listener")
        return
    for with_listener in sorted({False, args.listener}):
        f = middleware_floor(args.steps, args.joints, with_listener, args.serialized, args.clock)
        what = "with a listener" if with_listener else "two processes"
        print(f"rclpy lockstep round trip, {what}: {describe(f)}")


def describe(f: dict[str, float]) -> str:
    return (
        f"{f['round_trip_us']:.0f} us per step ({f['real_time_factor']:.2f}x real time at "
        f"{CONTROL_RATE_HZ:.0f} Hz)"
    )


if __name__ == "__main__":
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    main()
