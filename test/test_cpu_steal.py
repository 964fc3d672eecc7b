"""rig_common/core/cpu_steal.py: the hypervisor's share of the CPU time, from /proc/stat."""

from pathlib import Path

import pytest

from rig_common.core.cpu_steal import StealMeter, cpu_jiffies, describe


def write_stat(proc: Path, user: int, idle: int, steal: int) -> None:
    # user nice system idle iowait irq softirq steal guest guest_nice
    (proc / "stat").write_text(
        f"cpu  {user} 0 100 {idle} 0 0 0 {steal} 50 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n"
    )


def test_the_share_is_steal_over_all_ticks_between_two_readings(tmp_path):
    write_stat(tmp_path, user=1000, idle=5000, steal=100)
    meter = StealMeter(tmp_path)
    assert cpu_jiffies(tmp_path) == (6200, 100)  # guest (50) is inside user already
    write_stat(tmp_path, user=1300, idle=5200, steal=600)  # 300 + 200 + 500 ticks later
    assert meter.share() == pytest.approx(0.5)


def test_no_stat_or_no_tick_gives_none(tmp_path):
    assert StealMeter(tmp_path / "absent").share() is None
    write_stat(tmp_path, user=1, idle=1, steal=0)
    assert StealMeter(tmp_path).share() is None  # nothing has passed
    (tmp_path / "stat").write_text("intr 1 2 3\n")
    assert cpu_jiffies(tmp_path) is None


def test_the_report_warns_beyond_a_tenth():
    assert describe(None) == "steal time unknown (no /proc/stat)"
    assert describe(0.02) == "the hypervisor took 2.0 % of the CPU time (steal)"
    assert "oversubscribed" in describe(0.46) and "46.0 %" in describe(0.46)


def test_this_machine_has_a_reading():
    assert cpu_jiffies() is not None  # Linux: the figure the runs report is real
