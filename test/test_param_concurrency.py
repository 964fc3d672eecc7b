"""Rapid concurrent parameter sets from two clients over the standard services.

Both clients fire batches (some with one invalid value) as fast as the service answers; the
controller must answer every request, apply each accepted batch whole and no refused one, and
end with its snapshot, its ROS parameters and its control gains all equal.
"""

from __future__ import annotations

import random
import threading
import time

import pytest

N_REQUESTS = 60


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


def _client_loop(node_name: str, seed: int, results: list, errors: list) -> None:
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    rng = random.Random(seed)
    client_node = Node(node_name)
    ex = SingleThreadedExecutor()
    ex.add_node(client_node)
    cli = client_node.create_client(
        SetParametersAtomically, "/task_space_controller/set_parameters_atomically"
    )
    try:
        if not cli.wait_for_service(timeout_sec=10.0):
            errors.append("service not available")
            return
        for _ in range(N_REQUESTS):
            k1 = [round(rng.uniform(1.0, 8.0), 3), round(rng.uniform(1.0, 8.0), 3)]
            kr = [round(rng.uniform(10.0, 80.0), 3)] * 2
            bad = rng.random() < 0.3
            if bad:
                kr = [-1.0, 5.0]  # out of range: the whole batch must be refused
            req = SetParametersAtomically.Request(
                parameters=[
                    Parameter("k1", value=k1).to_parameter_msg(),
                    Parameter("kr", value=kr).to_parameter_msg(),
                ]
            )
            fut = cli.call_async(req)
            ex.spin_until_future_complete(fut, timeout_sec=10.0)
            if not fut.done():
                errors.append("no answer within 10 s")
                return
            res = fut.result().result
            results.append((k1, kr, bad, res.successful, res.reason))
    finally:
        client_node.destroy_node()


@pytest.mark.timeout(120)
def test_two_clients_setting_at_once_leave_a_consistent_node(ros):
    from rclpy.executors import SingleThreadedExecutor

    from wam_control.task_space_node import TaskSpaceControllerNode

    ctrl = TaskSpaceControllerNode()
    ex = SingleThreadedExecutor()
    ex.add_node(ctrl)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex.spin_once(0.02) for _ in iter(stop.is_set, True)])
    spinner.start()
    results: list[list] = [[], []]
    errors: list[str] = []
    clients = [
        threading.Thread(target=_client_loop, args=(f"client_{i}", i, results[i], errors))
        for i in range(2)
    ]
    try:
        for c in clients:
            c.start()
        for c in clients:
            c.join(90)
        time.sleep(0.2)
        snap = dict(ctrl.params.snapshot)
        ros_k1 = list(ctrl.get_parameter("k1").value)
        ros_kr = list(ctrl.get_parameter("kr").value)
        gains_k1 = ctrl.cycle.gains.k1.tolist()
        gains_kr = ctrl.cycle.gains.kr.tolist()
    finally:
        stop.set()
        spinner.join(5)
        ctrl.close()
        ctrl.destroy_node()
    assert not errors, errors
    assert all(len(r) == N_REQUESTS for r in results)  # every request answered
    for k1, kr, bad, ok, reason in results[0] + results[1]:
        assert ok != bad, (k1, kr, reason)
        if bad:
            assert "kr[0]" in reason
    accepted = {(tuple(k1), tuple(kr)) for k1, kr, bad, ok, _ in results[0] + results[1] if ok}
    # The final state is one accepted batch, whole (k1 and kr from the same request),
    # and the snapshot, the ROS parameters and the gains in use agree.
    assert (tuple(snap["k1"]), tuple(snap["kr"])) in accepted
    assert ros_k1 == list(snap["k1"]) == gains_k1
    assert ros_kr == list(snap["kr"]) == gains_kr
