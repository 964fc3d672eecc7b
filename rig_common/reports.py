"""Report of a run directory: figures (PNG) and the summary, from the bags alone."""

from __future__ import annotations

import json
from pathlib import Path


def report_run(run_dir: Path, wall_time: float | None = None) -> str:
    """Write <run>/figures/*.png and <run>/summary.json; print and return the summary text."""
    run_dir = Path(run_dir)
    if (run_dir / "task_space_controller").is_dir():
        from wam_control import chapter2_report as r

        log = r.load_signals(run_dir / "task_space_controller")
        summary = r.summarize(log)
        figs = r.figures(log, run_dir / "figures")
    else:
        raise FileNotFoundError(f"{run_dir}: no controller log of a known experiment in it")
    text = summary.text(wall_time)
    (run_dir / "summary.json").write_text(json.dumps(summary.as_dict(), indent=2) + "\n")
    print(text)
    print(f"  figures                    {', '.join(str(f) for f in figs)}")
    return text
