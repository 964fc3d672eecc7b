"""The chapter 3 comparison document (comparison.json) and Tables 3.1-3.3 made from it, on two
short headless runs: the keys the main job promises, the dissertation's printed figures, and the
tables showing the same numbers as the document."""

from __future__ import annotations

import json

import pytest

from octarm_control.chapter3_compare import comparison, markdown, seeds_summary
from octarm_control.chapter3_headless import run_chapter3
from octarm_control.chapter3_report import measures
from octarm_control.nn_rise_params import TUNED_FEEDBACK
from sim_bridge.octarm_plants import IDEAL


@pytest.fixture(scope="module")
def logs():
    ideal = dict(TUNED_FEEDBACK["ideal"])
    return tuple(
        run_chapter3(10.0, {**ideal, "network.enabled": on}, IDEAL) for on in (False, True)
    )


def test_the_document_holds_both_runs_beside_the_dissertation(logs):
    off, on = logs
    doc = json.loads(json.dumps(comparison(off, on, "ideal")))  # JSON-clean
    assert doc["plant"] == "ideal" and doc["windows_s"] == [5.0, 10.0]  # 60 s not recorded
    for key, col in (("M_e", 0), ("M_u", 1)):
        assert set(doc[key]) == {"without", "with", "dissertation_without", "dissertation_with"}
        for k, T in enumerate((5.0, 10.0)):
            assert doc[key]["without"][k] == pytest.approx(measures(off)[T][col])
            assert doc[key]["with"][k] == pytest.approx(measures(on)[T][col])
    # Tables 3.1 and 3.2 as printed (M_e cm^2 s, M_u psi^2 s)
    assert doc["M_e"]["dissertation_without"] == [13.14042, 27.32518]
    assert doc["M_e"]["dissertation_with"] == [8.06437, 9.19339]
    assert doc["M_u"]["dissertation_without"] == [54808.85, 148143.52]
    assert len(doc["max_e1_after_5s_cm"]) == 2
    assert 0.0 < doc["max_e1_after_5s_cm"][0] < 5.0


def test_the_tables_show_the_documents_figures(logs):
    doc = comparison(*logs, "ideal")
    text = markdown(doc)
    assert "Plant: ideal" in text
    assert "Table 3.1" in text and "Table 3.2" in text and "Table 3.3" not in text
    assert f"{doc['M_e']['without'][0]:.5f}" in text and f"{doc['M_e']['with'][1]:.5f}" in text
    change = 100.0 * (doc["M_e"]["with"][0] - doc["M_e"]["without"][0]) / doc["M_e"]["without"][0]
    assert f"{change:+.2f} %" in text
    assert (
        "-38.63 %" in text
    )  # the dissertation's own change at 5 s: (8.06437 - 13.14042) / 13.14042


def test_the_seed_spread_is_carried_into_the_document():
    runs = [{"M_e": {"5": 1.0}}] * 5
    study = {
        "network": {"network.xi_max": 0.1},
        "without": {"runs": runs, "M_e": {"5": {"mean": 2.0, "std": 0.5}},
                    "M_u": {"5": {"mean": 9.0, "std": 1.0}}, "at_limits": {"mean": 0.1}},
        "with": {"runs": runs, "M_e": {"5": {"mean": 1.5, "std": 0.4}},
                 "M_u": {"5": {"mean": 8.0, "std": 1.0}}, "at_limits": {"mean": 0.2}},
        "change_pct": {"M_e": {"5": {"mean": -25.0, "std": 3.0}},
                       "M_u": {"5": {"mean": -11.1, "std": 2.0}}},
    }  # fmt: skip
    sd = seeds_summary(study)
    assert sd["seeds"] == 5 and sd["M_e"]["change_pct"]["5"] == [-25.0, 3.0]
    assert sd["M_u"]["without"]["5"] == [9.0, 1.0] and sd["at_limits_with"] == 0.2
