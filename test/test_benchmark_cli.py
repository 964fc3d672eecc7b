"""`rig benchmark`: a figure that cannot be measured is reported, and the others still are."""

from __future__ import annotations

import pytest

from rig_common.tools import benchmark


def test_a_failed_run_is_reported_and_the_other_sections_still_run(monkeypatch, capsys):
    def failing(exp, duration, work):
        raise RuntimeError(f"{exp.name} realtime: graph failed (wam_bridge exited with 1)")

    calls = []
    monkeypatch.setattr(benchmark, "bench_realtime", failing)
    monkeypatch.setattr(benchmark, "bench_core", lambda exp: calls.append(exp.name) or ["  ok"])
    rc = benchmark.main(["--sections", "14", "--only", "chapter2_planar", "chapter3_octarm"])
    out = capsys.readouterr().out
    assert rc == 1
    assert out.count("FAILED: ") == 2 and "wam_bridge exited with 1" in out
    assert calls == ["chapter2_planar", "chapter3_octarm"]  # section 4 ran for both
    assert "2 figure(s) could not be measured" in out


def test_an_unexpected_error_is_not_hidden(monkeypatch):
    def broken(exp):
        raise KeyError("total.cycles")

    monkeypatch.setattr(benchmark, "bench_core", broken)
    with pytest.raises(KeyError):
        benchmark.main(["--sections", "4", "--only", "chapter2_planar"])


def test_the_header_names_the_host_and_how_busy_it_was(tmp_path):
    (tmp_path / "sys/kernel").mkdir(parents=True)
    (tmp_path / "pressure").mkdir()
    cpu = "processor\t: {}\nmodel name\t: AMD EPYC 7B13\ncpu MHz\t\t: 2596.158\n\n"
    (tmp_path / "cpuinfo").write_text(cpu.format(0) + cpu.format(1))
    (tmp_path / "sys/kernel/osrelease").write_text("6.18.44-fc\n")
    (tmp_path / "pressure/cpu").write_text(
        "some avg10=2.73 avg60=1.97 avg300=0.53 total=1821584\n"
        "full avg10=0.00 avg60=0.00 avg300=0.00 total=0\n"
    )
    assert benchmark.machine(tmp_path) == (
        "AMD EPYC 7B13, 2596 MHz, Linux 6.18.44-fc, CPU pressure avg60 1.97 %"
    )
    assert benchmark.machine(tmp_path / "absent") == "CPU model unknown"
