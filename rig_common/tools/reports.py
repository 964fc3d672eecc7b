"""Report of a run directory: figures (PNG), the summary, and one self-contained HTML page,
all from the bags alone.

The experiment's own report function (Experiment.report) computes its figures and summary; this
module adds what every experiment shares: summary.json, report.html (figures embedded, the
summary metrics as a table, the parameters in force at start and every change, the run's
provenance), and a progress bar over the stages.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

REPORT_HTML = "report.html"


def flatten_summary(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts -> dotted keys; lists/tuples of numbers -> key[i] (one metric each)."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_summary(value, name + "."))
        elif isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            for i, v in enumerate(value):
                out[f"{name}[{i}]"] = v
        else:
            out[name] = value
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def html_page(
    title: str,
    text: str,
    summary: Mapping[str, Any],
    figures: list[Path],
    run_info: Mapping[str, Any],
    parameters: Any,
) -> str:
    """One self-contained page (PNG figures inlined as data URIs)."""
    from rig_common.analysis.runs import format_value

    esc = html.escape
    rows = "".join(
        f"<tr><td>{esc(k)}</td><td>{esc(_fmt(v))}</td></tr>"
        for k, v in flatten_summary(summary).items()
    )
    info_rows = "".join(
        f"<tr><td>{esc(str(k))}</td><td>{esc(str(v))}</td></tr>" for k, v in run_info.items()
    )
    params = ""
    for node, values in sorted(parameters.initial.items()):
        items = "".join(
            f"<tr><td>{esc(k)}</td><td>{esc(format_value(v))}</td></tr>"
            for k, v in sorted(values.items())
        )
        params += f"<h3>{esc(node)}</h3><table>{items}</table>"
    changes = "".join(
        f"<tr><td>{c.stamp_ns * 1e-9:.3f}</td><td>{esc(c.node)}</td><td>{esc(c.name)}</td>"
        f"<td>{esc(format_value(c.value))}</td></tr>"
        for c in parameters.changes
    )
    figs = "".join(
        f'<figure><img alt="{esc(f.name)}" src="data:image/png;base64,'
        f'{base64.b64encode(f.read_bytes()).decode()}"><figcaption>{esc(f.name)}</figcaption>'
        "</figure>"
        for f in figures
        if f.suffix == ".png" and f.is_file()
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}
table {{ border-collapse: collapse; margin-bottom: 1em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 8px; font-size: 90%; }}
figure {{ display: inline-block; margin: 0.5em; }} img {{ max-width: 520px; }}
pre {{ background: #f6f6f6; padding: 1em; }}
</style></head><body>
<h1>{esc(title)}</h1>
<pre>{esc(text)}</pre>
<h2>Figures</h2>{figs or "<p>(none)</p>"}
<h2>Summary metrics</h2><table><tr><th>metric</th><th>value</th></tr>{rows}</table>
<h2>Run</h2><table>{info_rows}</table>
<h2>Parameters at start</h2>{params or "<p>(no /parameter_events)</p>"}
<h2>Parameter changes</h2>
<table><tr><th>t [s]</th><th>node</th><th>parameter</th><th>value</th></tr>{changes}</table>
</body></html>
"""


def report_run(run_dir: Path, wall_time: float | None = None) -> str:
    """Write <run>/figures/*.png, <run>/summary.json and <run>/report.html; print and return
    the summary text."""
    from rig_common.analysis.progress import bar
    from rig_common.analysis.runs import open_run
    from rig_common.core.experiments import run_report

    run_dir = Path(run_dir)
    progress = bar(f"report {run_dir.name}", total=3, unit="stage")
    try:
        rep = run_report(run_dir, wall_time)
        progress.update()
        (run_dir / "summary.json").write_text(json.dumps(rep.summary, indent=2) + "\n")
        run = open_run(run_dir)
        params = run.parameters()
        text = rep.text + _recording_lines(run_dir, run.experiment)
        progress.update()
        page = html_page(
            f"{run.experiment or 'run'}: {run_dir.name}",
            text,
            rep.summary,
            list(rep.figures),
            dict(run.info),
            params,
        )
        (run_dir / REPORT_HTML).write_text(page, encoding="utf-8")
        progress.update()
    finally:
        progress.close()
    print(text)
    print(f"  figures                    {', '.join(str(f) for f in rep.figures)}")
    print(f"  report                     {run_dir / REPORT_HTML}")
    return text


def _recording_lines(run_dir: Path, experiment: str | None) -> str:
    """ "\n  recording ..." for each topic of the bridge's own log that the recording has too
    (what the recording lacks of it), or "" where the run has no such pair of bags."""
    from rig_common.analysis.recording_loss import run_recording_losses
    from rig_common.core.experiments import get_experiment

    try:
        nodes = get_experiment(experiment or "").nodes
    except KeyError:
        return ""
    bridge = next((n.name for n in nodes if n.module.startswith("sim_bridge.")), None)
    losses = run_recording_losses(run_dir, bridge) if bridge else []
    return "".join(f"\n  recording                  {loss.describe()}" for loss in losses)
