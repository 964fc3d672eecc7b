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
    change_pct,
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


def plant_of_run(path: Path) -> str:
    """The plant (sim_bridge/octarm_plants.py) that the run at `path` simulated, from the
    bridge's parameters in its logs ("unknown" without them)."""
    from rig_common.analysis.runs import open_run
    from rig_common.core.experiment_spec import RUN_INFO
    from sim_bridge.octarm_plants import plant_name

    path = Path(path)
    run_dir = path if (path / RUN_INFO).is_file() else path.parent
    if not (run_dir / RUN_INFO).is_file():
        return "unknown"
    initial = open_run(run_dir).parameters().initial
    bridge = next((v for k, v in initial.items() if k.strip("/") == "octarm_bridge"), None)
    return plant_name(bridge) if bridge else "unknown"


def comparison(log_off: SignalLog, log_on: SignalLog, plant: str) -> dict:
    """The comparison document (comparison.json): M_e and M_u at 5, 10, 60 s without and with
    the network beside the dissertation's, the max |e_1| after 5 s, the plant's name."""
    m_off, m_on = measures(log_off), measures(log_on)
    windows = [T for T in WINDOWS_S if T in m_off and T in m_on]
    s_off, s_on = summarize(log_off), summarize(log_on)
    doc: dict = {"plant": plant, "windows_s": windows}
    for key, i in (("M_e", 0), ("M_u", 1)):
        doc[key] = {
            "without": [m_off[T][i] for T in windows],
            "with": [m_on[T][i] for T in windows],
            "dissertation_without": [DISSERTATION[T][2 * i] for T in windows],
            "dissertation_with": [DISSERTATION[T][2 * i + 1] for T in windows],
        }
    doc["max_e1_after_5s_cm"] = [s_off.max_abs_error_after_5s_cm, s_on.max_abs_error_after_5s_cm]
    doc["without"], doc["with"] = s_off.as_dict(), s_on.as_dict()
    return doc


def seeds_summary(study: dict) -> dict:
    """The mean and spread over the noise seeds (chapter3_study final_comparison), keyed as the
    comparison: M_e and M_u {without, with, change_pct} per window, each [mean, std]."""
    out: dict = {"seeds": len(study["without"]["runs"]), "network": study["network"]}
    for key in ("M_e", "M_u"):
        out[key] = {
            side: {w: [v["mean"], v["std"]] for w, v in study[side][key].items()}
            for side in ("without", "with")
        }
        out[key]["change_pct"] = {
            w: [v["mean"], v["std"]] for w, v in study["change_pct"][key].items()
        }
    for side in ("without", "with"):
        out[f"at_limits_{side}"] = study[side]["at_limits"]["mean"]
    return out


def markdown(doc: dict) -> str:
    """Tables 3.1-3.3 from the comparison document."""
    out = [f"Plant: {doc['plant']} (sim_bridge/octarm_plants.py).", ""]
    for k, T in enumerate(doc["windows_s"]):
        e, u = ({n: v[k] for n, v in doc[key].items()} for key in ("M_e", "M_u"))
        out += [
            f"Table {TABLE_NUMBER[T]}: performance measures over the first {T:g} s "
            "(M_e in cm^2 s, M_u in psi^2 s)",
            "",
            "| | without feedforward | with feedforward | change | dissertation without | "
            "dissertation with | dissertation change |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r, fmt in (("M_e", e, ".5f"), ("M_u", u, ".6g")):
            out.append(
                f"| {name} | {r['without']:{fmt}} | {r['with']:{fmt}} | "
                f"{change_pct(r['without'], r['with']):+.2f} % | "
                f"{r['dissertation_without']:{fmt}} | {r['dissertation_with']:{fmt}} | "
                f"{change_pct(r['dissertation_without'], r['dissertation_with']):+.2f} % |"
            )
        out.append("")
    off, on = doc["without"], doc["with"]
    (p0, p1), (q0, q1) = off["pressure_range_psi"], on["pressure_range_psi"]
    e_off, e_on = doc["max_e1_after_5s_cm"]
    out += [
        f"Max |e_1| after 5 s: {e_off:.3f} cm without, {e_on:.3f} cm with the network "
        "(dissertation, with: +-0.3 cm).",
        f"Commanded pressures: {p0:.2f}..{p1:.2f} psi without, {q0:.2f}..{q1:.2f} psi with.",
        f"Weight norms with the network: max ||W|| {on['max_norm_W']:.4g}, "
        f"max ||V|| {on['max_norm_V']:.4g}.",
    ]
    if "seeds" in doc:
        sd = doc["seeds"]
        out += ["", f"Over {sd['seeds']} encoder-noise seeds (headless), change with the network:"]
        for key in ("M_e", "M_u"):
            out.append(
                f"- {key}: "
                + ", ".join(
                    f"{w} s {m:+.1f} +- {s:.1f} %" for w, (m, s) in sd[key]["change_pct"].items()
                )
            )
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("without", type=Path, help="run with network.enabled = false")
    ap.add_argument("with_", metavar="with", type=Path, help="run with network.enabled = true")
    ap.add_argument("--output", type=Path)
    ap.add_argument("--seeds", type=Path, help="chapter3_study seeds JSON: add its mean and spread")
    args = ap.parse_args(argv)
    log_off, log_on = _log(args.without), _log(args.with_)
    if network_enabled(log_off) or not network_enabled(log_on):
        ap.error("the first run must have the network off, the second on")
    out = args.output or args.without.resolve().parent / "chapter3_comparison"
    out.mkdir(parents=True, exist_ok=True)
    doc = comparison(log_off, log_on, plant_of_run(args.without))
    doc["runs"] = [str(args.without), str(args.with_)]
    if args.seeds:
        doc["seeds"] = seeds_summary(json.loads(args.seeds.read_text()))
    text = markdown(doc)
    (out / "tables_3_1-3_3.md").write_text(text)
    (out / "comparison.json").write_text(json.dumps(doc, indent=2, default=float) + "\n")
    figs = figures(log_off, out) + figures(log_on, out)
    print(text)
    print(f"figures: {', '.join(str(f) for f in figs)}")
    print(f"tables:  {out / 'tables_3_1-3_3.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
