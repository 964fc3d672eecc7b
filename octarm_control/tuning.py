"""Tuning the feedback gains K_s, lambda_1, lambda_2, beta on the model, network off (--substeps:
the plant's physics sub-steps per cycle, to check a candidate on a finer integration).

The dissertation's values were lost (docs/sources/dissertation_gaps.md); it tuned the feedback
alone "to obtain a fast system response while minimizing the overshoot and oscillations", then
added the network with
those gains unchanged. Here the same, by search on the headless model: each candidate runs the
experiment with the network off and is scored by M_e (3.19) over the run; candidates whose
error oscillates (sustained sign changes at high frequency) or whose commands sit at the
pressure limits are rejected. The network plays no part in the choice.

    python -m octarm_control.tuning --duration 20
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from octarm_control.chapter3_headless import run_chapter3
from octarm_control.chapter3_report import measures


def score(gains: dict, duration: float, substeps: int = 1) -> dict:
    log = run_chapter3(
        duration, {"network.enabled": False, **gains}, {"physics_substeps": substeps}
    )
    t, e = log.t, log.group("e1_cm")
    p = log.group("p_cmd_psi")
    late = t >= 5.0
    me = measures(log, (duration,))[duration][0]
    # Oscillation: RMS of the error's high-pass part (above ~2 Hz) after 5 s.
    de = np.diff(e[late], axis=0)
    osc = float(np.sqrt(np.mean(de**2)) * 500.0) if late.any() else np.inf
    sat = float(np.mean((p[late] <= 0.0) | (p[late] >= 130.0)))
    ok = bool(np.all(np.isfinite(e)) and np.abs(e).max() < 20.0)
    return dict(
        M_e=float(me) if ok else np.inf,
        max_e_after_5s=float(np.abs(e[late]).max()),
        rate_rms=osc,
        saturated=sat,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--ks", type=float, nargs="+", default=[1.0, 3.0, 10.0])
    ap.add_argument("--lambda1", type=float, nargs="+", default=[2.0, 5.0, 10.0])
    ap.add_argument("--lambda2", type=float, nargs="+", default=[1.0, 3.0])
    ap.add_argument("--beta", type=float, nargs="+", default=[0.0, 20.0])
    ap.add_argument("--beta3-ratio", type=float, default=0.5, help="section 3 beta / others")
    ap.add_argument("--substeps", type=int, default=1, help="the plant's physics sub-steps")
    args = ap.parse_args()
    for ks, l1, l2, b in itertools.product(args.ks, args.lambda1, args.lambda2, args.beta):
        g = {
            "ks": [ks] * 9,
            "lambda_1": l1,
            "lambda_2": l2,
            "beta": [b] * 6 + [b * args.beta3_ratio] * 3,
        }
        t0 = time.perf_counter()
        s = score(g, args.duration, args.substeps)
        print(
            f"ks {ks:7.3f} l1 {l1:6.2f} l2 {l2:6.2f} beta {b:7.2f}: M_e {s['M_e']:10.4f} "
            f"max|e|>5s {s['max_e_after_5s']:8.3f} cm  de rms {s['rate_rms']:8.3f} cm/s  "
            f"sat {s['saturated']:.2f}  ({time.perf_counter() - t0:.1f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
