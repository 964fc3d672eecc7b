"""Report of a run directory: figures (PNG) and the summary, from the bags alone."""

from __future__ import annotations

import json
from pathlib import Path


def report_run(run_dir: Path, wall_time: float | None = None) -> str:
    """Write <run>/figures/*.png and <run>/summary.json; print and return the summary text."""
    from rig_common.experiments import run_report

    run_dir = Path(run_dir)
    rep = run_report(run_dir, wall_time)
    (run_dir / "summary.json").write_text(json.dumps(rep.summary, indent=2) + "\n")
    print(rep.text)
    print(f"  figures                    {', '.join(str(f) for f in rep.figures)}")
    return rep.text
