"""`rig benchmark`: a figure that cannot be measured is reported, and the others still are."""

from __future__ import annotations

import pytest

from rig_common import benchmark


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
