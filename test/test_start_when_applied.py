"""Real time: a controller's cycle starts afresh until the bridge applies its commands."""

import logging
from types import SimpleNamespace

from rig_common.ros.controller_shell import ControllerShell


class _Node(ControllerShell):
    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.stats = {"cycles": 0}
        self.params = SimpleNamespace(snapshot={"k1": (2.5, 2.0)})
        self.cycle = "first"
        self.made = 0

    def get_logger(self):
        return logging.getLogger("test")

    def fresh(self, snapshot) -> str:
        assert snapshot is self.params.snapshot  # built with the parameters in force
        self.made += 1
        return f"fresh {self.made}"


def test_cycles_restart_until_a_nonzero_effort_then_run_on():
    node = _Node(lockstep=False)
    node.start_when_applied([0.0, 0.0], node.fresh)
    node.start_when_applied([0.0, 0.0], node.fresh)
    assert node.cycle == "fresh 2" and not node.started
    node.start_when_applied([0.0, 80.4], node.fresh)  # this cycle is the experiment's first
    assert node.cycle == "fresh 3" and node.started
    node.start_when_applied([0.0, 0.0], node.fresh)  # the watchdog later: keep the state
    assert node.cycle == "fresh 3" and node.made == 3


def test_a_source_without_efforts_starts_at_once():
    node = _Node(lockstep=False)
    node.start_when_applied([], node.fresh)
    assert node.started and node.made == 1


def test_lockstep_never_restarts():
    node = _Node(lockstep=True)
    node.stats["cycles"] = 5
    node.start_when_applied([0.0, 0.0], node.fresh)
    assert node.cycle == "first" and node.made == 0 and node.started


def test_an_arm_away_from_the_start_keeps_the_cycle_fresh_until_it_is_there():
    node = _Node(lockstep=False)
    node.start_when_applied([12.0, -3.0], node.fresh, at_start=False)  # homing torques
    node.start_when_applied([8.0, -1.0], node.fresh, at_start=False)
    assert not node.started and node.made == 2
    node.start_when_applied([0.4, 0.1], node.fresh, at_start=True)
    assert node.started and node.cycle == "fresh 3"
