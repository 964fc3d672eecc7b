"""Bridge safety (command validation, clamping, watchdog), the camera, live parameters."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from rig_common.core.inputs import InvalidMessage
from rig_common.core.parameters import ParameterError
from sim_bridge.camera import VirtualCamera
from sim_bridge.command_hold import CommandHold, hold_steps


def test_command_hold_keeps_last_good_and_goes_safe_when_stale():
    hold = CommandHold(2, [0.0, 0.0], timeout=0.1)
    np.testing.assert_array_equal(hold.current(0.0), [0.0, 0.0])  # nothing received yet
    hold.accept([1.0, 2.0], now=1.0)
    for bad in ([1.0], [np.nan, 1.0], [np.inf, 0.0], []):
        with pytest.raises(InvalidMessage):
            hold.accept(bad, now=1.01)
    np.testing.assert_array_equal(hold.current(1.05), [1.0, 2.0])  # last good one kept
    np.testing.assert_array_equal(hold.current(1.2), [0.0, 0.0])  # watchdog: safe command
    assert hold.refused == 4 and hold.accepted == 1


def test_command_hold_applies_one_command_for_at_most_max_hold_steps():
    hold = CommandHold(2, [0.0, 0.0], timeout=1.0, max_hold_steps=3)
    hold.accept([1.0, 2.0], now=0.0)
    applied = [hold.current(0.001 * k).tolist() for k in range(5)]  # one call per step
    assert applied == [[1.0, 2.0]] * 3 + [[0.0, 0.0]] * 2
    assert hold.hold_limited == 2 and not hold.stale(0.004)  # not the watchdog's doing
    hold.accept([3.0, 4.0], now=0.005)  # a new command: applied again, for 3 steps
    assert [hold.current(0.005).tolist() for _ in range(4)][2:] == [[3.0, 4.0], [0.0, 0.0]]
    hold.max_hold_steps = 0  # no limit: held until the watchdog's timeout
    hold.accept([5.0, 6.0], now=0.01)
    assert all(hold.current(0.5).tolist() == [5.0, 6.0] for _ in range(100))
    assert hold.current(1.02).tolist() == [0.0, 0.0] and hold.hold_limited == 3


@pytest.mark.parametrize(("seconds", "steps"), [(0.0, 0), (0.005, 5), (0.0054, 5), (1e-4, 1)])
def test_command_max_hold_in_steps(seconds, steps):
    assert hold_steps(seconds, 1e-3) == steps


def test_camera_defaults_pass_the_true_pose_every_step():
    cam = VirtualCamera(rate=0.0, delay=0.0, noise_std=0.0, seed=0, step_dt=1e-3)
    p, q = np.array([0.75, 0.25, 0.0]), np.array([0, 0, 0, 1.0])
    for k in range(5):
        stamp, pp, qq = cam.sample(k * 1_000_000, p, q)
        np.testing.assert_array_equal(qq, q)
        assert stamp == k * 1_000_000
        np.testing.assert_array_equal(pp, p)


def test_camera_delay_and_rate():
    cam = VirtualCamera(rate=100.0, delay=0.005, noise_std=0.0, seed=0, step_dt=1e-3)
    out = [cam.sample(k * 1_000_000, np.full(3, k), np.array([0, 0, 0, 1.0])) for k in range(30)]
    published = [(k, o[0]) for k, o in enumerate(out) if o is not None]
    assert published == [(5, 0), (15, 10_000_000), (25, 20_000_000)]


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


class BridgeProbe:
    """A real-time WAM bridge in this process with a probe node that sends effort commands and
    records the efforts each joint state reports (what the bridge applied), spun on a thread."""

    def __init__(self, **overrides: float) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from sim_bridge.wam_bridge_node import WamBridgeNode

        self._msg = Float64MultiArray
        self.bridge = WamBridgeNode(
            parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]
        )
        self.probe = Node("probe")
        self._pub = self.probe.create_publisher(Float64MultiArray, "effort_commands", 10)
        self.efforts: list[list[float]] = []
        self.probe.create_subscription(
            JointState, "joint_states", lambda m: self.efforts.append(list(m.effort)), 10
        )
        self._ex = SingleThreadedExecutor()
        self._ex.add_node(self.bridge)
        self._ex.add_node(self.probe)
        self._stop = threading.Event()
        self._spinner = threading.Thread(
            target=lambda: [self._ex.spin_once(0.05) for _ in iter(self._stop.is_set, True)]
        )

    def __enter__(self) -> BridgeProbe:
        self._spinner.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._spinner.join(5)
        self.bridge.close()
        self.bridge.destroy_node()
        self.probe.destroy_node()

    def send(self, values: list[float], for_s: float) -> None:
        """Publish `values` every 10 ms for `for_s` seconds."""
        t_end = time.monotonic() + for_s
        while time.monotonic() < t_end:
            self._pub.publish(self._msg(data=values))
            time.sleep(0.01)


@pytest.mark.timeout(120)
def test_bridge_clamps_refuses_and_watchdogs(ros):
    """Realtime bridge in-process: effort in joint_states shows what was applied."""
    from robot_models.wam_model import TORQUE_LIMITS

    with BridgeProbe(command_timeout=0.3) as rig:
        rig.send([1000.0, -1000.0], 0.5)  # beyond the limits: clamped
        clamped = rig.efforts[-1]
        rig.send([float("nan"), 1.0], 0.1)  # refused: last good command kept
        kept = rig.efforts[-1]
        rig.send([1.0, 2.0, 3.0], 0.1)  # wrong length: refused
        kept2 = rig.efforts[-1]
        time.sleep(0.8)  # silence: watchdog
        silent = rig.efforts[-1]
    lim = [TORQUE_LIMITS[0], TORQUE_LIMITS[3]]
    np.testing.assert_allclose(clamped, [lim[0], -lim[1]])
    np.testing.assert_allclose(kept, clamped)
    np.testing.assert_allclose(kept2, clamped)
    np.testing.assert_allclose(silent, [0.0, 0.0])
    assert rig.bridge.stats["refused"] >= 2 and rig.bridge.stats["watchdog"] >= 1


def test_planar2_locked_joints_and_limits_from_the_model():
    from sim_bridge.wam_sim import WamSim

    with WamSim("wam_planar2") as sim:
        assert sim.n_joints == 2
        applied = sim.step(np.array([500.0, -500.0]))
        np.testing.assert_allclose(np.abs(applied), sim.torque_limits)


@pytest.mark.timeout(120)
def test_bridge_command_max_hold_is_applied_and_tuned_live(ros):
    """A command every 10 ms: with command_max_hold 5 ms each one acts 5 steps, then zero
    torque until the next (counted, not the watchdog); set to 0 live, every step gets one."""
    from rclpy.parameter import Parameter

    with BridgeProbe(command_timeout=1.0, command_max_hold=0.005) as rig:
        rig.send([10.0, -10.0], 0.5)
        first = rig.efforts.index([10.0, -10.0])  # before it: the safe command of the start
        limited = list(rig.efforts[first:])
        counted = rig.bridge.stats["hold_limited"]
        change = rig.bridge.set_parameters([Parameter("command_max_hold", value=0.0)])
        assert change[0].successful
        rig.send([10.0, -10.0], 0.2)
        mark = len(rig.efforts)
        rig.send([10.0, -10.0], 0.5)
        unlimited = list(rig.efforts[mark:])
    assert [10.0, -10.0] in limited and [0.0, 0.0] in limited
    assert counted >= limited.count([0.0, 0.0]) > 0
    assert unlimited and all(e == [10.0, -10.0] for e in unlimited)
    assert rig.bridge.stats["watchdog"] == 0


@pytest.mark.timeout(60)
def test_controller_parameters_atomic_and_refused_with_reason(ros):
    from rclpy.parameter import Parameter

    from wam_control.task_space_node import TaskSpaceControllerNode

    node = TaskSpaceControllerNode()
    try:
        before = node.params.snapshot
        result = node.set_parameters_atomically(
            [Parameter("k1", value=[3.0, 3.0]), Parameter("kr", value=[-5.0, 1.0])]
        )
        assert not result.successful and "kr[0]" in result.reason
        assert node.params.snapshot is before  # nothing applied
        assert list(node.get_parameter("k1").value) == [2.5, 2.0]
        result = node.set_parameters([Parameter("phi_j_initial", value=[0.5, 0.3])])[0]
        assert not result.successful and "read-only" in result.reason
        result = node.set_parameters([Parameter("k1", value="fast")])[0]
        assert not result.successful
        result = node.set_parameters([Parameter("phi_j_lower", value=[0.9, 0.1])])[0]
        assert not result.successful and "phi_j_initial" in result.reason
        result = node.set_parameters([Parameter("k1", value=[4.0, 1.0])])[0]
        assert result.successful
        assert node.params.snapshot["k1"] == (4.0, 1.0)
        assert node.cycle.gains.k1.tolist() == [4.0, 1.0]
    finally:
        node.close()
        node.destroy_node()


def test_only_values_that_change_are_reported_changed(ros):
    """`ros2 param load` sets every parameter of its file: the node reports (logs, records in
    its log) only those whose values differ from the ones in force."""
    from rclpy.parameter import Parameter

    from wam_control.task_space_node import TaskSpaceControllerNode

    node = TaskSpaceControllerNode()
    heard = []
    node.params.on_change = lambda changes, snap: heard.append(dict(changes))
    try:
        k1, kr = node.params.snapshot["k1"], node.params.snapshot["kr"]
        same = [Parameter("k1", value=list(k1)), Parameter("kr", value=list(kr))]
        assert all(r.successful for r in node.set_parameters(same))
        assert heard == []
        new_kr = [kr[0] + 1.0, kr[1]]
        assert node.set_parameters_atomically([same[0], Parameter("kr", value=new_kr)]).successful
        assert heard == [{"kr": new_kr}]
    finally:
        node.close()
        node.destroy_node()


def test_startup_parameters_are_validated_too():
    from rig_common.core.parameters import ParamTable  # noqa: F401 - the table is the one source
    from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS

    with pytest.raises(ParameterError, match="has 7 joints"):
        WAM_BRIDGE_PARAMS.snapshot({"configuration": "wam7"})


def test_config_files_match_the_parameter_tables():
    from rig_common.cli.main import main

    assert main(["config", "--check"]) == 0
