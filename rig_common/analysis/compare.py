"""`rig compare RUN RUN ...`: metrics and parameter differences side by side, overlaid plots.

Generic over experiments: the metric rows are the experiment's summary dict flattened
(`rig_common.tools.reports.flatten_summary`), so each chapter's own table comes from its summary
(chapter 2: error statistics and final estimates; chapter 3: M_e and M_u at 5, 10 and 60 s;
chapter 4: time to grasp, joint error, contacts), in the order the summary lists them. The
parameter rows are the parameters whose values at start differ, plus the changes made during
each run. The plots overlay every named-signal group common to the runs.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.analysis.progress import progress
from rig_common.analysis.runs import Run, format_value, open_run
from rig_common.core.signals import load_signals
from rig_common.tools.reports import flatten_summary

MAX_COMPONENTS = 4  # per overlaid figure; larger groups show their first ones


def load_summary(run: Run) -> dict[str, Any]:
    """A run directory's summary.json, else computed now by its experiment's report (from the
    bags); {} for a lone bag (a re-run: only the signal rows apply)."""
    if run.run_dir != run.path:
        return {}
    path = run.path / "summary.json"
    if path.is_file():
        return json.loads(path.read_text())
    from rig_common.core.experiments import run_report

    return run_report(run.path).summary


def signal_rows(runs: Sequence[Run]) -> list[tuple[str, list[Any]]]:
    """max |x| of every signal (groups of at most MAX_COMPONENTS) of the named-signal topics
    common to the runs: rows that apply to any experiment and to re-run bags."""
    topic_sets = [r.named_signal_topics() for r in runs]
    common = [t for t in topic_sets[0] if all(t in s for s in topic_sets[1:])]
    rows = []
    for topic in common:
        logs = [load_signals(s[topic], topic) for s in topic_sets]
        for group in logs[0].groups():
            names = [n for n in logs[0].names if n == group or n.startswith(group + ".")]
            if len(names) > MAX_COMPONENTS:
                continue
            for n in names:
                values = [
                    float(np.max(np.abs(g.values[:, g.names.index(n)]))) if n in g.names else None
                    for g in logs
                ]
                rows.append((f"max |{n}|", values))
    return rows


@dataclass(frozen=True)
class Comparison:
    labels: list[str]
    experiments: list[str]
    metrics: list[tuple[str, list[Any]]]
    parameters: list[tuple[str, list[Any]]]
    figures: list[Path]

    def text(self) -> str:
        width = max([len(r[0]) for r in self.metrics + self.parameters] + [10])
        cols = [max(12, len(lb)) for lb in self.labels]

        def row(name: str, values: Sequence[Any]) -> str:
            cells = [_cell(v).rjust(w) for v, w in zip(values, cols, strict=True)]
            return f"  {name.ljust(width)}  " + "  ".join(cells)

        lines = [row("run", self.labels), row("experiment", self.experiments), "metrics"]
        lines += [row(name, values) for name, values in self.metrics]
        lines.append("parameters (differences at start; changes during the run)")
        lines += [row(name, values) for name, values in self.parameters] or ["  (identical)"]
        return "\n".join(lines)


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return format_value(v)


def metric_rows(summaries: Sequence[dict[str, Any]]) -> list[tuple[str, list[Any]]]:
    flat = [flatten_summary(s) for s in summaries]
    keys: list[str] = []
    for f in flat:
        keys += [k for k in f if k not in keys]
    return [(k, [f.get(k) for f in flat]) for k in keys]


def parameter_rows(runs: Sequence[Run]) -> list[tuple[str, list[Any]]]:
    hists = [r.parameters() for r in runs]
    names: list[tuple[str, str]] = []
    for h in hists:
        for node, params in h.initial.items():
            names += [(node, p) for p in params if (node, p) not in names]
    rows = []
    for node, p in names:
        if p == "log.directory":
            continue
        values = [h.initial.get(node, {}).get(p) for h in hists]
        if any(format_value(v) != format_value(values[0]) for v in values):
            rows.append((f"{node} {p}", values))
    for i, h in enumerate(hists):
        for c in h.changes:
            values: list[Any] = [None] * len(runs)
            values[i] = c.value
            rows.append((f"{c.node} {c.name} @ {c.stamp_ns * 1e-9:.3f} s", values))
    return rows


def overlay_figures(runs: Sequence[Run], out_dir: Path) -> list[Path]:
    """One PNG per named-signal group common to every run, the runs overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    topic_sets = [r.named_signal_topics() for r in runs]
    common = [t for t in topic_sets[0] if all(t in s for s in topic_sets[1:])]
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for topic in common:
        logs = [load_signals(s[topic], topic) for s in progress(topic_sets, f"load {topic}")]
        for group in progress(logs[0].groups(), f"plot {topic}", unit="fig"):
            names = [n for n in logs[0].names if n == group or n.startswith(group + ".")]
            names = names[:MAX_COMPONENTS]
            fig, axes = plt.subplots(
                len(names), 1, sharex=True, figsize=(8, 1.2 + 1.8 * len(names))
            )
            axes = [axes] if len(names) == 1 else list(axes)
            for run, log in zip(runs, logs, strict=True):
                for ax, name in zip(axes, names, strict=True):
                    if name in log.names:
                        ax.plot(log.t, log.values[:, log.names.index(name)], lw=1, label=run.label)
                    ax.set_ylabel(name)
                    ax.grid(True)
            axes[0].set_title(f"{topic}: {group}")
            axes[0].legend(fontsize=7)
            axes[-1].set_xlabel("time [s]")
            fig.tight_layout()
            path = out_dir / f"{topic.strip('/').replace('/', '_')}_{group}.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            paths.append(path)
    return paths


def compare(paths: Sequence[str | Path], out_dir: Path, plots: bool = True) -> Comparison:
    """Compare runs (run directories or bags); writes compare.txt, compare.json, compare.html
    and the overlaid PNGs under out_dir."""
    runs = [open_run(p) for p in paths]
    summaries = [load_summary(r) if r.info else {} for r in progress(runs, "summaries")]
    figures = overlay_figures(runs, out_dir) if plots else []
    labels = [r.label for r in runs]
    labels = [
        f"{r.path.parent.name}/{lb}" if labels.count(lb) > 1 else lb
        for r, lb in zip(runs, labels, strict=True)
    ]
    comp = Comparison(
        labels=labels,
        experiments=[r.experiment or "-" for r in runs],
        metrics=metric_rows(summaries) + signal_rows(runs),
        parameters=parameter_rows(runs),
        figures=figures,
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "compare.txt").write_text(comp.text() + "\n")
    (out_dir / "compare.json").write_text(
        json.dumps(
            {
                "runs": [str(r.path) for r in runs],
                "metrics": {k: v for k, v in comp.metrics},
                "parameters": {k: v for k, v in comp.parameters},
            },
            indent=2,
            default=str,
        )
        + "\n"
    )
    (out_dir / "compare.html").write_text(_html(comp, runs), encoding="utf-8")
    return comp


def _html(comp: Comparison, runs: Sequence[Run]) -> str:
    import base64

    esc = html.escape
    head = "".join(f"<th>{esc(lb)}</th>" for lb in comp.labels)

    def table(rows: list[tuple[str, list[Any]]]) -> str:
        body = "".join(
            f"<tr><td>{esc(n)}</td>" + "".join(f"<td>{esc(_cell(v))}</td>" for v in vals) + "</tr>"
            for n, vals in rows
        )
        return f"<table><tr><th></th>{head}</tr>{body}</table>"

    figs = "".join(
        f'<figure><img src="data:image/png;base64,{base64.b64encode(f.read_bytes()).decode()}">'
        f"<figcaption>{esc(f.name)}</figcaption></figure>"
        for f in comp.figures
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>compare</title>'
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 8px;font-size:90%}img{max-width:560px}"
        "figure{display:inline-block}</style></head><body>"
        f"<h1>Comparison of {len(runs)} runs</h1>"
        f"<p>{'<br>'.join(esc(str(r.path)) for r in runs)}</p>"
        f"<h2>Metrics</h2>{table(comp.metrics)}"
        f"<h2>Parameters</h2>{table(comp.parameters)}"
        f"<h2>Overlaid signals</h2>{figs}</body></html>\n"
    )
