"""The chapter 3 study: feedback tuned by a stated rule, a plant accepted against the
dissertation's baseline, and the network judged by a protocol stated before its runs.

    python -m octarm_control.chapter3_study tune --plant hysteretic      # the feedback rule
    python -m octarm_control.chapter3_study accept --plant hysteretic    # the baseline check
    python -m octarm_control.chapter3_study network --plant hysteretic   # the network protocol
    python -m octarm_control.chapter3_study all --output DIR             # the three, to JSON

All runs are headless (chapter3_headless.run_chapter3: the graph's numbers), two at a time.

Feedback rule (the dissertation's "fast system response while minimizing the overshoot and
oscillations", network off). Every candidate of FEEDBACK_GRID runs the first TUNE_S seconds on
the encoder-noise seeds TUNE_SEEDS. A candidate is rejected when, on any seed, the error
diverges (|e_1| > 20 cm) or oscillates (the error's content above 1 Hz after 2 s, e_1 less its
1 s moving mean, over OSCILLATION_CM RMS; the candidates fall on either side of a gap there).
Of the rest, the lowest mean M_e over TUNE_S wins, once its loop is the same on the plant
integrated in SUBSTEPS physics sub-steps per cycle (not diverging or oscillating, M_e within
25 %); else the next. The time at the pressure limits is reported,
not judged: on a plant with hysteresis it is set by the plant (the actuators that must vent),
about the same for every gain set.

Plant acceptance. With the rule's gains, network off, 60 s on seeds FINAL_SEEDS: the mean M_e and
M_u at 5, 10 and 60 s each within 25 % of Tables 3.1-3.3 ("without"), and a steady error (the
RMS of e_1 over 30-60 s at least half of that over 5-10 s).

Network protocol, with the feedback frozen. sat()'s bound xi (= xi_min = xi_max) and the input
scaling are the two free choices. A uniform scale s of the input x (3.11) equals gamma_2 s^2 from
zero weights (V_hat grows as s, V_hat^T x as s^2; the leakage is linear in V_hat), so the input
scaling is searched as gamma_2 (test_octarm_network). Every pair of NETWORK_GRID runs the first
TUNE_S seconds on FINAL_SEEDS; the lowest mean M_e over TUNE_S wins (the 60 s figure is out of
sample). Then that pair, and the network off, run 60 s on FINAL_SEEDS: mean and spread of M_e and
M_u at 5, 10, 60 s, the time at the pressure limits and the weight norms.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from octarm_control.chapter3_headless import run_chapter3
from octarm_control.chapter3_report import DISSERTATION, WINDOWS_S, change_pct, measures
from octarm_control.nn_rise_params import TUNED_FEEDBACK, TUNED_NETWORK
from sim_bridge.octarm_plants import PLANTS

PRESSURE_MAX_PSI = 130.0
TUNE_S = 10.0
TUNE_SEEDS = (0, 1)
FINAL_SEEDS = (0, 1, 2, 3, 4)
OSCILLATION_CM = 0.1
DIVERGED_CM = 20.0
TOLERANCE = 0.25  # of the dissertation's figures
SETTLE_S = 2.0
SUBSTEPS = 4
FEEDBACK_GRID = {
    "ks": (0.0, 0.5, 1.0, 2.0),
    "lambda_1": (2.0, 4.0, 8.0),
    "lambda_2": (1.0, 3.0),
    "beta": (0.0, 6.25, 12.5, 25.0),  # sections 1-2; section 3 gets half (the text's "smaller")
}
NETWORK_GRID = {
    "xi": (0.01, 0.03, 0.1, 0.3, 1.0, 3.0),
    "gamma_2": (50.0, 500.0, 5000.0),  # input scale 0.32, 1, 3.2
}


# The plants the calibration tried, each from the ideal one (octarm_plants.IDEAL) with effects
# of a McKibben arm added (sim_bridge/README_octarm.md, "Actuation effects"): one at a time,
# then combined; the absolute play with and without venting.
NOISE = {"encoder_noise": 5e-5}
CANDIDATE_PLANTS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "encoder noise 0.05 mm": NOISE,
    "relative play rho 0.3": {**NOISE, "pressure_hysteresis_relative": 0.3},
    "relative play, slew 60 psi/s": {
        **NOISE,
        "pressure_hysteresis_relative": 0.3,
        "regulator_slew_rate": 60.0,
    },
    "play 6 psi, venting": {**NOISE, "pressure_hysteresis": 6.0},
    "play 6 psi, held at vent": {
        **NOISE,
        "pressure_hysteresis": 6.0,
        "vent_resets_hysteresis": False,
    },
    "play 8 psi, held at vent": {
        **NOISE,
        "pressure_hysteresis": 8.0,
        "vent_resets_hysteresis": False,
    },
}


def calibrate(workers: int = 2) -> dict[str, Any]:
    """For every candidate plant: the feedback rule, then the acceptance with its choice. The
    first accepted plant wins; with none, the closest (the least worst ratio, in log)."""
    from sim_bridge.octarm_plants import IDEAL

    rows = []
    for name, effects in CANDIDATE_PLANTS.items():
        plant = {**IDEAL, **effects}
        tuned = tune_feedback(plant, workers)
        gains = tuned["chosen"]["gains"]
        acc = accept_plant(plant, feedback_gains(**gains), workers)
        worst = max(abs(np.log(r)) for r in acc["ratios"]["M_e"] + acc["ratios"]["M_u"])
        rows.append({
            "name": name,
            "plant": plant,
            "gains": gains,
            "kept": sum(c["rejected"] is None for c in tuned["candidates"]),
            "ratios": acc["ratios"],
            "rms_e1_cm": {
                w: float(np.mean([r["rms_e1_cm"][w] for r in acc["runs"]]))
                for w in ("5-10", "30-60")
            },
            "steady": acc["steady"],
            "accepted": acc["accepted"],
            "worst_log_ratio": float(worst),
        })  # fmt: skip
        print(
            f"{name}: {gains}, M_e ratios {np.round(acc['ratios']['M_e'], 2).tolist()}, "
            f"M_u ratios {np.round(acc['ratios']['M_u'], 2).tolist()}, accepted {acc['accepted']}",
            file=sys.stderr,
            flush=True,
        )
    accepted = [r for r in rows if r["accepted"]]
    best = accepted[0] if accepted else min(rows, key=lambda r: r["worst_log_ratio"])
    return {"candidates": rows, "chosen": best["name"], "accepted": bool(accepted)}


def feedback_gains(ks: float, lambda_1: float, lambda_2: float, beta: float) -> dict[str, Any]:
    """The controller overrides of one feedback candidate."""
    return {
        "ks": [ks] * 9,
        "lambda_1": lambda_1,
        "lambda_2": lambda_2,
        "beta": [beta] * 6 + [beta / 2.0] * 3,
    }


def network_gains(xi: float, gamma_2: float) -> dict[str, Any]:
    return {"network.xi_min": xi, "network.xi_max": xi, "network.gamma_v": gamma_2}


Plant = str | Mapping[str, Any]  # a name of PLANTS, or bridge parameter values


def _bridge(plant: Plant) -> dict[str, Any]:
    return dict(PLANTS[plant] if isinstance(plant, str) else plant)


def run_metrics(
    plant: Plant, controller: Mapping[str, Any], seed: int, duration: float
) -> dict[str, Any]:
    """One headless run on `plant` and encoder-noise seed `seed`: its figures."""
    bridge = _bridge(plant)
    model = bridge.pop("model", None)  # what-if OctarmParameters (chapter3_diagnose), probes only
    log = run_chapter3(duration, controller, {**bridge, "encoder_seed": seed}, model=model)
    t, e, p = log.t, log.group("e1_cm"), log.group("p_cmd_psi")
    windows = tuple(T for T in WINDOWS_S if duration >= T) or (duration,)
    m = measures(log, windows)
    late = t >= SETTLE_S
    k = int(round(1.0 / np.median(np.diff(t))))  # 1 s moving mean
    finite = bool(np.all(np.isfinite(e)))

    def rms(a: float, b: float) -> float:
        w = (t >= a) & (t < b)
        return float(np.sqrt(np.mean(e[w] ** 2))) if w.any() else float("nan")

    return {
        "seed": seed,
        "M_e": {f"{T:g}": m[T][0] for T in m},
        "M_u": {f"{T:g}": m[T][1] for T in m},
        "diverged": (not finite) or float(np.abs(e).max()) > DIVERGED_CM,
        "oscillation_cm": _above_1hz(e[late], k) if finite else float("inf"),
        "command_oscillation_psi": _above_1hz(p[late], k) if finite else float("inf"),
        "at_limits": float(np.mean((p[late] <= 0.0) | (p[late] >= PRESSURE_MAX_PSI))),
        "rms_e1_cm": {"5-10": rms(5.0, 10.0), "30-60": rms(30.0, 60.0)},
        "max_e1_after_5s_cm": float(np.abs(e[t >= 5.0]).max()) if duration > 5.0 else None,
        "max_norm_W": float(log.group("norm_W").max()),
        "max_norm_V": float(log.group("norm_V").max()),
    }


def _above_1hz(a: np.ndarray, k: int) -> float:
    """RMS of `a` less its k-sample moving mean (k samples: 1 s): its content above ~1 Hz."""
    cs = np.cumsum(np.vstack([np.zeros((1, a.shape[1])), a]), axis=0)
    mov = (cs[k:] - cs[:-k]) / k
    return float(np.sqrt(np.mean((a[k // 2 : k // 2 + mov.shape[0]] - mov) ** 2)))


def _run(args: tuple[str, dict, int, float]) -> dict[str, Any]:
    return run_metrics(*args)


def run_all(jobs: Sequence[tuple[str, dict, int, float]], workers: int = 2) -> list[dict]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_run, jobs, chunksize=1))


def _mean(runs: Sequence[dict], key: str, window: str) -> float:
    return float(np.mean([r[key][window] for r in runs]))


def tune_feedback(plant: Plant, workers: int = 2) -> dict[str, Any]:
    """The feedback rule (module docstring): every candidate, and the one chosen."""
    grid = [feedback_gains(*c) for c in itertools.product(*FEEDBACK_GRID.values())]
    jobs = [(plant, {"network.enabled": False, **g}, s, TUNE_S) for g in grid for s in TUNE_SEEDS]
    runs = run_all(jobs, workers)
    n = len(TUNE_SEEDS)
    rows = []
    for i, g in enumerate(grid):
        rs = runs[i * n : (i + 1) * n]
        reason = (
            "diverged" if any(r["diverged"] for r in rs)
            else "oscillates" if max(r["oscillation_cm"] for r in rs) > OSCILLATION_CM
            else None
        )  # fmt: skip
        rows.append({
            "gains": {k: g[k] if k in ("lambda_1", "lambda_2") else g[k][0] for k in g},
            "M_e_10s": _mean(rs, "M_e", f"{TUNE_S:g}"),
            "oscillation_cm": max(r["oscillation_cm"] for r in rs),
            "command_oscillation_psi": max(r["command_oscillation_psi"] for r in rs),
            "at_limits": max(r["at_limits"] for r in rs),
            "rejected": reason,
        })  # fmt: skip
    # The best first; a choice must hold on the plant integrated in SUBSTEPS physics sub-steps
    # per cycle (a loop that works at one step size only rests on a numerical artefact).
    best = None
    fine = {**_bridge(plant), "physics_substeps": SUBSTEPS}
    for row in sorted((r for r in rows if r["rejected"] is None), key=lambda r: r["M_e_10s"]):
        g = {"network.enabled": False, **feedback_gains(**row["gains"])}
        rs = run_all([(fine, g, s, TUNE_S) for s in TUNE_SEEDS], workers)
        m_e = _mean(rs, "M_e", f"{TUNE_S:g}")
        if (
            not any(r["diverged"] for r in rs)
            and max(r["oscillation_cm"] for r in rs) <= OSCILLATION_CM
            and abs(m_e / row["M_e_10s"] - 1.0) <= TOLERANCE
        ):
            best = {**row, "M_e_10s_substeps": m_e}
            break
        row["rejected"] = f"not the same loop at {SUBSTEPS} sub-steps (M_e {m_e:.4g})"
    return {"plant": plant, "candidates": rows, "chosen": best}


def accept_plant(plant: Plant, feedback: Mapping[str, Any], workers: int = 2) -> dict[str, Any]:
    """The baseline check with the frozen `feedback` (controller overrides), network off."""
    runs = run_all(_baseline_jobs(plant, feedback), workers)
    out: dict[str, Any] = {"plant": plant, "runs": runs, "ratios": {}}
    ok = True
    for key, col in (("M_e", 0), ("M_u", 2)):
        ratios = [_mean(runs, key, f"{T:g}") / DISSERTATION[T][col] for T in WINDOWS_S]
        out["ratios"][key] = ratios
        ok &= all(abs(r - 1.0) <= TOLERANCE for r in ratios)
    early = np.mean([r["rms_e1_cm"]["5-10"] for r in runs])
    late = np.mean([r["rms_e1_cm"]["30-60"] for r in runs])
    out["steady"] = bool(late >= 0.5 * early)
    out["accepted"] = bool(ok and out["steady"])
    return out


def _spread(runs: Sequence[dict], key: str) -> dict[str, dict[str, float]]:
    return {w: _mean_std([r[key][w] for r in runs]) for w in runs[0][key]}


def network_protocol(
    plant: Plant,
    feedback: Mapping[str, Any],
    workers: int = 2,
    baseline: Sequence[dict] | None = None,
) -> dict[str, Any]:
    """The network protocol (module docstring): every pair tried, the choice, its 60 s runs.
    baseline: accept_plant's runs of the same plant and feedback (the 60 s runs without the
    network, not run again)."""
    grid = list(itertools.product(*NETWORK_GRID.values()))
    n = len(FINAL_SEEDS)
    jobs = [
        (plant, {**feedback, "network.enabled": True, **network_gains(*g)}, s, TUNE_S)
        for g in grid
        for s in FINAL_SEEDS
    ]
    runs = run_all(jobs, workers)
    tried = [
        {
            "xi": g[0],
            "gamma_2": g[1],
            "M_e_10s": _mean(runs[i * n : (i + 1) * n], "M_e", f"{TUNE_S:g}"),
            "diverged": any(r["diverged"] for r in runs[i * n : (i + 1) * n]),
        }
        for i, g in enumerate(grid)
    ]
    best = min((r for r in tried if not r["diverged"]), key=lambda r: r["M_e_10s"])
    chosen = network_gains(best["xi"], best["gamma_2"])
    final = final_comparison(plant, feedback, chosen, workers, baseline)
    return {"plant": plant, "tried": tried, "chosen": best, **final}


def _mean_std(values: Sequence[float]) -> dict[str, float]:
    return {"mean": float(np.mean(values)), "std": float(np.std(values, ddof=1))}


def _baseline_jobs(plant: Plant, feedback: Mapping[str, Any]) -> list[tuple]:
    """The 60 s runs without the network on FINAL_SEEDS (the acceptance's and the comparison's)."""
    return [(plant, {**feedback, "network.enabled": False}, s, 60.0) for s in FINAL_SEEDS]


def final_comparison(
    plant: Plant,
    feedback: Mapping[str, Any],
    network: Mapping[str, Any],
    workers: int = 2,
    baseline: Sequence[dict] | None = None,
) -> dict[str, Any]:
    """60 s without and with the network (controller overrides `network`) on FINAL_SEEDS: mean
    and spread of M_e, M_u and of their change, the time at the pressure limits, the weights.
    baseline: the runs without the network, when accept_plant has made them already."""
    with_network = [
        (plant, {**feedback, "network.enabled": True, **network}, s, 60.0) for s in FINAL_SEEDS
    ]
    if baseline is None:
        n = len(FINAL_SEEDS)
        final = run_all(_baseline_jobs(plant, feedback) + with_network, workers)
        off, on = final[:n], final[n:]
    else:
        off, on = list(baseline), run_all(with_network, workers)

    def side(runs: Sequence[dict]) -> dict[str, Any]:
        return {
            "M_e": _spread(runs, "M_e"),
            "M_u": _spread(runs, "M_u"),
            "at_limits": _mean_std([r["at_limits"] for r in runs]),
            "max_e1_after_5s_cm": _mean_std([r["max_e1_after_5s_cm"] for r in runs]),
            "max_norm_W": _mean_std([r["max_norm_W"] for r in runs]),
            "max_norm_V": _mean_std([r["max_norm_V"] for r in runs]),
            "runs": list(runs),
        }

    change = {
        key: {
            w: _mean_std([change_pct(a[key][w], b[key][w]) for a, b in zip(off, on, strict=True)])
            for w in off[0][key]
        }
        for key in ("M_e", "M_u")
    }
    return {"network": dict(network), "without": side(off), "with": side(on), "change_pct": change}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("step", choices=("calibrate", "tune", "accept", "network", "all", "seeds"))
    ap.add_argument("--plant", default="hysteretic", choices=sorted(PLANTS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--output", type=Path, help="write each step's JSON here")
    args = ap.parse_args(argv)
    steps = ("tune", "accept", "network") if args.step == "all" else (args.step,)
    feedback = dict(TUNED_FEEDBACK[args.plant])
    baseline = None  # the acceptance's runs, for the network step of `all`
    for step in steps:
        if step == "calibrate":
            result = calibrate(args.workers)
        elif step == "tune":
            result = tune_feedback(args.plant, args.workers)
            if args.step == "all":  # the next steps take the rule's choice
                feedback = feedback_gains(**result["chosen"]["gains"])
        elif step == "accept":
            result = accept_plant(args.plant, feedback, args.workers)
            baseline = result["runs"]
        elif step == "seeds":  # the defaults' comparison on the seeds (the main job's)
            network = TUNED_NETWORK[args.plant]
            result = final_comparison(args.plant, feedback, network, args.workers)
        else:
            result = network_protocol(args.plant, feedback, args.workers, baseline)
        text = json.dumps(result, indent=1)
        if args.output:
            args.output.mkdir(parents=True, exist_ok=True)
            name = step if step == "calibrate" else f"{step}_{args.plant}"
            (args.output / f"{name}.json").write_text(text + "\n")
        print(f"== {step} {args.plant}", file=sys.stderr)
        print(_summary(step, result))
    return 0


def _summary(step: str, r: dict) -> str:
    if step == "calibrate":
        return f"chosen: {r['chosen']} (accepted: {r['accepted']})"
    if step == "tune":
        return f"chosen: {r['chosen']}"
    if step == "accept":
        return (
            f"M_e / dissertation {np.round(r['ratios']['M_e'], 2).tolist()}, "
            f"M_u / dissertation {np.round(r['ratios']['M_u'], 2).tolist()}, "
            f"steady {r['steady']}, accepted {r['accepted']}"
        )
    ch = r["change_pct"]
    return (
        f"network {r['network']}; M_e change % "
        + ", ".join(f"{w} s {v['mean']:+.1f} +- {v['std']:.1f}" for w, v in ch["M_e"].items())
        + "; M_u change % "
        + ", ".join(f"{w} s {v['mean']:+.1f} +- {v['std']:.1f}" for w, v in ch["M_u"].items())
    )


if __name__ == "__main__":
    raise SystemExit(main())
