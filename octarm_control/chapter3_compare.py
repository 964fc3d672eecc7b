"""Tables 3.1-3.3 from two chapter 3 runs (network off, network on), beside the dissertation's.

    python -m octarm_control.chapter3_compare RUN_WITHOUT RUN_WITH [--output DIR]

Each RUN is a run directory of `rig experiment chapter3` (or the controller's log directory in
it). Prints the tables and writes DIR/tables_3_1-3_3.md, DIR/comparison.json and the figures
Figs. 3.4-3.9 (default DIR: the parent of the two runs, chapter3_comparison/).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from octarm_control.chapter3_report import (
    DISSERTATION,
    WINDOWS_S,
    SignalLog,
    figures,
    load_signals,
    measures,
    network_enabled,
    summarize,
)

TABLE_NUMBER = {5.0: "3.1", 10.0: "3.2", 60.0: "3.3"}


def _log(path: Path) -> SignalLog:
    path = Path(path)
    sub = path / "nn_rise_controller"
    return load_signals(sub if sub.is_dir() else path)


def improvement(without: float, with_: float) -> float:
    """Percentage drop of a measure from `without` to `with_` (the dissertation's figures)."""
    return 100.0 * (without - with_) / without


def compare(log_off: SignalLog, log_on: SignalLog) -> dict:
    m_off, m_on = measures(log_off), measures(log_on)
    rows = {}
    for T in WINDOWS_S:
        if T not in m_off or T not in m_on:
            continue
        (e0, u0), (e1, u1) = m_off[T], m_on[T]
        d = DISSERTATION[T]
        rows[T] = dict(
            M_e_without=e0,
            M_e_with=e1,
            M_u_without=u0,
            M_u_with=u1,
            M_e_improvement_pct=improvement(e0, e1),
            M_u_change_pct=100.0 * (u1 - u0) / u0,
            dissertation=dict(
                M_e_without=d[0],
                M_e_with=d[1],
                M_u_without=d[2],
                M_u_with=d[3],
                M_e_improvement_pct=improvement(d[0], d[1]),
                M_u_change_pct=100.0 * (d[3] - d[2]) / d[2],
            ),
        )
    return rows


def markdown(rows: dict, s_off, s_on) -> str:
    out = []
    for T, r in rows.items():
        d = r["dissertation"]
        out += [
            f"Table {TABLE_NUMBER[T]}: performance measures over the first {T:g} s "
            "(M_e in cm^2 s, M_u in psi^2 s)",
            "",
            "| | without feedforward | with feedforward | change | dissertation without | "
            "dissertation with | dissertation change |",
            "|---|---|---|---|---|---|---|",
            f"| M_e | {r['M_e_without']:.5f} | {r['M_e_with']:.5f} | "
            f"{-r['M_e_improvement_pct']:+.2f} % | {d['M_e_without']:.5f} | "
            f"{d['M_e_with']:.5f} | {-d['M_e_improvement_pct']:+.2f} % |",
            f"| M_u | {r['M_u_without']:.6g} | {r['M_u_with']:.6g} | "
            f"{r['M_u_change_pct']:+.2f} % | {d['M_u_without']:.6g} | {d['M_u_with']:.6g} | "
            f"{d['M_u_change_pct']:+.2f} % |",
            "",
        ]
    out += [
        f"Max |e_1| after 5 s: {s_off.max_abs_error_after_5s_cm:.3f} cm without, "
        f"{s_on.max_abs_error_after_5s_cm:.3f} cm with the network (dissertation, with: "
        "+-0.3 cm).",
        f"Commanded pressures: {s_off.pressure_range_psi[0]:.2f}..{s_off.pressure_range_psi[1]:.2f}"
        f" psi without, {s_on.pressure_range_psi[0]:.2f}..{s_on.pressure_range_psi[1]:.2f} psi "
        "with.",
        f"Weight norms with the network: max ||W|| {s_on.max_norm_W:.4g}, "
        f"max ||V|| {s_on.max_norm_V:.4g}.",
    ]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("without", type=Path, help="run with network.enabled = false")
    ap.add_argument("with_", metavar="with", type=Path, help="run with network.enabled = true")
    ap.add_argument("--output", type=Path)
    args = ap.parse_args(argv)
    log_off, log_on = _log(args.without), _log(args.with_)
    if network_enabled(log_off) or not network_enabled(log_on):
        ap.error("the first run must have the network off, the second on")
    out = args.output or args.without.resolve().parent / "chapter3_comparison"
    out.mkdir(parents=True, exist_ok=True)
    s_off, s_on = summarize(log_off), summarize(log_on)
    rows = compare(log_off, log_on)
    text = markdown(rows, s_off, s_on)
    (out / "tables_3_1-3_3.md").write_text(text)
    doc = {
        "tables": {f"{k:g}": v for k, v in rows.items()},
        "without": s_off.as_dict(),
        "with": s_on.as_dict(),
        "runs": [str(args.without), str(args.with_)],
    }
    (out / "comparison.json").write_text(json.dumps(doc, indent=2, default=float) + "\n")
    figs = figures(log_off, out) + figures(log_on, out)
    print(text)
    print(f"figures: {', '.join(str(f) for f in figs)}")
    print(f"tables:  {out / 'tables_3_1-3_3.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
