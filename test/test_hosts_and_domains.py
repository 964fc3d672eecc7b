"""The graph across two "hosts" (network namespaces + veth, over UDP), and two experiments on
different ROS domains at once that must not see each other."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from rig_common.core.experiments import build_graph
from rig_common.tools.netns import NetnsUnavailable, run_split, two_hosts
from wam_control.chapter2_experiment import CHAPTER2
from wam_control.chapter2_headless import run_chapter2
from wam_control.chapter2_report import load_signals

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def hosts():
    try:
        with two_hosts() as h:
            yield h
    except NetnsUnavailable as exc:
        pytest.skip(f"cannot create network namespaces here: {exc}")


def test_lockstep_across_hosts_equals_headless(hosts, tmp_path):
    result, nbytes = run_split("chapter2", tmp_path / "split", "lockstep", 2.0, hosts)
    assert result.ok, result
    assert nbytes > 100_000, f"only {nbytes} bytes crossed the link"
    log = load_signals(tmp_path / "split" / "task_space_controller")
    np.testing.assert_array_equal(log.values, run_chapter2(2.0).values)


def test_realtime_across_hosts_runs(hosts, tmp_path):
    result, nbytes = run_split("chapter2", tmp_path / "split_rt", "realtime", 3.0, hosts)
    assert result.ok, result
    log = load_signals(tmp_path / "split_rt" / "task_space_controller")
    assert len(log.stamps_ns) > 300 and nbytes > 50_000


def test_two_domains_do_not_see_each_other(tmp_path):
    base = int(os.environ["ROS_DOMAIN_ID"])
    graphs = []
    for i, domain in enumerate((base, base + 101 if base + 101 <= 232 else base - 1)):
        g = build_graph(CHAPTER2, tmp_path / f"d{i}", timing_mode="lockstep", duration=2.0)
        g.env["ROS_DOMAIN_ID"] = str(domain)
        graphs.append(g)
    for g in graphs:
        g.start()
    results = [g.run(timeout_s=120) for g in graphs]
    assert all(r.ok for r in results), results
    from rig_common.bag.reader import read_messages

    headless = run_chapter2(2.0).values
    for i in range(2):
        out = tmp_path / f"d{i}"
        np.testing.assert_array_equal(load_signals(out / "task_space_controller").values, headless)
        n = sum(1 for _ in read_messages(out / "recording", topics=["/joint_states"]))
        assert n == 2000, f"graph {i} recorded {n} joint states: it heard the other domain"
        assert "'step_timeouts': 0" in (out / "logs" / "wam_bridge.log").read_text()


def test_launcher_limits_discovery_to_localhost_by_default(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    g = build_graph(CHAPTER2, tmp_path / "env", duration=1.0)
    assert g.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    g = build_graph(CHAPTER2, tmp_path / "env2", duration=1.0, discovery="subnet")
    assert g.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert Path(tmp_path / "env2" / "run.yaml").read_text().count("SUBNET") == 1


def test_installed_fast_dds_has_no_dds_security(tmp_path):
    """SROS2 needs Fast DDS built with -DSECURITY=ON; the PyPI wheels are not (checked here).

    A tripwire: if a future wheel brings the security plugins, this fails, and the graph should
    then be tested with enclaves (authentication + encryption), as docs/reliability.md says."""
    import subprocess
    import sys

    (tmp_path / "keystore" / "enclaves" / "probe").mkdir(parents=True)
    env = dict(
        os.environ,
        ROS_SECURITY_ENABLE="true",
        ROS_SECURITY_STRATEGY="Enforce",
        ROS_SECURITY_KEYSTORE=str(tmp_path / "keystore"),
        ROS_SECURITY_ENCLAVE_OVERRIDE="/probe",
    )
    code = "import rclpy; rclpy.init(); rclpy.create_node('security_probe'); print('created')"
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert "created" not in r.stdout
    assert "doesn't have the security libraries" in r.stderr, r.stderr[-2000:]
