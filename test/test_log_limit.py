"""Rate-limited log lines (rig_common/core/log_limit.py): one line per kind per period, the message
formatted only when printed, and no node left on rclpy's per-call-costly throttle."""

from pathlib import Path

from rig_common.core.log_limit import LogLimit

ROOT = Path(__file__).resolve().parents[1]


class FakeLogger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, msg: str) -> None:
        self.lines.append(("info", msg))

    def warning(self, msg: str) -> None:
        self.lines.append(("warn", msg))

    def error(self, msg: str) -> None:
        self.lines.append(("error", msg))


def test_one_line_per_key_per_period_and_lazy_messages():
    now = [100.0]
    log = FakeLogger()
    say = LogLimit(log, period_s=1.0, clock=lambda: now[0])
    formatted = []

    def message() -> str:
        formatted.append(now[0])
        return f"late at {now[0]}"

    assert say.warn("late", message)
    for t in (100.1, 100.5, 100.99):
        now[0] = t
        assert not say.warn("late", message)
        assert say.due("other") is (t == 100.1)  # another key has its own period
    now[0] = 101.0
    assert say.warn("late", message)
    assert say.error("bad", "bad input")
    assert say.info("homing", "homing")
    assert log.lines == [
        ("warn", "late at 100.0"),
        ("warn", "late at 101.0"),
        ("error", "bad input"),
        ("info", "homing"),
    ]
    assert formatted == [100.0, 101.0]  # suppressed lines were never formatted


def test_no_node_uses_rclpys_throttle():
    """rclpy's throttle_duration_sec inspects the caller's source before it throttles (~0.4 ms
    a call): in a 1 kHz loop that is the cycle's whole budget."""
    offenders = [
        str(p.relative_to(ROOT))
        for d in ("rig_common", "sim_bridge", "wam_control", "octarm_control")
        for p in (ROOT / d).rglob("*.py")
        if p.name != "log_limit.py" and "throttle_duration_sec=" in p.read_text()
    ]
    assert offenders == []


def test_an_rclpy_logger_takes_every_severity():
    """rclpy raises when one call site logs at two severities; each severity has its own."""
    import rclpy.logging

    say = LogLimit(rclpy.logging.get_logger("log_limit_test"), period_s=0.0)
    for _ in range(2):
        assert say.info("a", "info line")
        assert say.warn("b", "warn line")
        assert say.error("c", "error line")
