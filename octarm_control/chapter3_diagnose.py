"""Diagnostics of the chapter 3 loop on the model (why the network does not help; README).

Two checks, both headless and ROS-free:

    python -m octarm_control.chapter3_diagnose substeps [--duration 4]
        the feedback alone (network off, the node's gains) with the physics integrated in
        1, 2, 4, 8 sub-steps per 2 ms cycle: max |e_1| per half second and the fraction of
        saturated commands. A loop whose stability depends on the integration step size is
        resting on a numerical artefact of the plant, not on its physics.

    python -m octarm_control.chapter3_diagnose signal [--duration 20] [--substeps 1]
        the learning signal e_2 + zeta of (3.15)-(3.18) as the controller computes it (from
        the encoder lengths and the filtered velocity) against the same signal from the
        simulator's exact lengths and rates, after 5 s: RMS of each, their correlation, the
        fraction of samples beyond xi (where sat() clips) and the correlation of the two
        saturated signals, plus where the true e_2's power lies in frequency.

    python -m octarm_control.chapter3_diagnose plant [--regulator-time-constant 0.05]
            [--friction-scale 5] [--duration 60]
        a what-if plant, harder than the model (slower regulators, more Coulomb friction),
        with the feedback gains unchanged: M_e (3.19) over 5, 10 and 60 s without and with the
        network, and its change. Whether a plant the feedback tracks worse lets the network
        help more (octarm_control/README.md, fifth pass).

The simulator's exact lengths are read here for diagnosis only; the controller never sees them.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Mapping
from typing import Any

import numpy as np

from control_core.neural_network import DirtyDerivative
from octarm_control.chapter3_headless import run_chapter3
from octarm_control.nn_rise_cycle import CM_PER_M, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS


def substep_table(
    duration: float, controller: Mapping[str, Any] | None = None, substeps=(1, 2, 4, 8)
) -> dict[int, tuple[list[float], float]]:
    """{n: (max |e_1| per 0.5 s window, fraction of commands at 0 or 130 psi)}, network off."""
    out = {}
    for n in substeps:
        log = run_chapter3(
            duration, {"network.enabled": False, **(controller or {})}, {"physics_substeps": n}
        )
        t, e, p = log.t, log.group("e1_cm"), log.group("p_cmd_psi")
        wins = [
            float(np.abs(e[(t >= a) & (t < a + 0.5)]).max()) for a in np.arange(0, duration, 0.5)
        ]
        out[n] = (wins, float(np.mean((p <= 0.0) | (p >= 130.0))))
    return out


def learning_signal(
    duration: float,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
    t_from: float = 5.0,
) -> dict[str, Any]:
    """Measured against true e_2 + zeta (network off: the signal the network would learn from)."""
    from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
    from sim_bridge.octarm_sim import make_sim

    cp = NN_RISE_PARAMS.snapshot({"network.enabled": False, **(controller or {})})
    bp = OCTARM_BRIDGE_PARAMS.snapshot(bridge)
    dt = 1.0 / bp["physics_rate"]
    dt_ns = int(round(1e9 * dt))
    cycle = NnRiseCycle(cp)
    true_dd = DirtyDerivative(9, cp["network.epsilon"])
    steps = int(round(duration / dt))
    k0 = int(round(t_from / dt))
    meas = np.zeros((steps - k0, 9))
    true = np.zeros((steps - k0, 9))
    e2_true = np.zeros((steps - k0, 9))
    with make_sim(bp) as sim:
        for k in range(steps):
            cycle.update(k * dt_ns, sim.measured_lengths())
            length, rate = sim.true_lengths()
            e1 = cycle._qd[0] - CM_PER_M * length
            e2 = cycle._qd[1] - CM_PER_M * rate + cp["lambda_1"] * e1  # (3.6)-(3.7), exact
            zeta = true_dd.update(e2)  # (3.17)
            if k >= k0:
                c = cycle.core
                meas[k - k0] = np.add(c.e2, c.zeta)
                true[k - k0] = e2 + zeta
                e2_true[k - k0] = e2
            true_dd.advance(dt)  # (3.18)
            sim.step_pa(cycle.command_pa)
    xi = cp["network.xi_max"]
    sm, st = np.clip(meas, -xi, xi), np.clip(true, -xi, xi)
    f = np.fft.rfftfreq(len(e2_true), dt)
    power = (np.abs(np.fft.rfft(e2_true - e2_true.mean(0), axis=0)) ** 2).sum(axis=1)
    edges = (0.0, 3.0, 15.0, 60.0, 150.0, 0.5 / dt + 1.0)
    bands = {
        f"{a:g}-{b:g} Hz": float(power[(f >= a) & (f < b)].sum() / power.sum())
        for a, b in itertools.pairwise(edges)
    }
    return {
        "rms_measured": float(np.sqrt(np.mean(meas**2))),
        "rms_true": float(np.sqrt(np.mean(true**2))),
        "corr": float(np.corrcoef(meas.ravel(), true.ravel())[0, 1]),
        "beyond_xi_measured": float(np.mean(np.abs(meas) > xi)),
        "corr_saturated": float(np.corrcoef(sm.ravel(), st.ravel())[0, 1]),
        "true_e2_power": bands,
    }


def plant_probe(
    duration: float, controller: Mapping[str, Any], tau: float, friction_scale: float
) -> dict[bool, list[float]]:
    """M_e over (5, 10, duration) s, network off (False) and on (True), on the what-if plant."""
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.chapter3_report import measures
    from robot_models.octarm_model import OctarmParameters

    friction = OctarmParameters().coulomb_friction
    model = {"coulomb_friction": tuple(friction_scale * f for f in friction)}
    windows = (5.0, 10.0, duration)
    out = {}
    for on in (False, True):
        log = run_chapter3(
            duration,
            {**controller, "network.enabled": on},
            {"regulator_time_constant": tau},
            model=model,
        )
        m = measures(log, windows)
        out[on] = [m[w][0] for w in windows]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("check", choices=("substeps", "signal", "plant"))
    ap.add_argument("--regulator-time-constant", type=float, default=0.05)
    ap.add_argument("--friction-scale", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--substeps", type=int, default=1)
    ap.add_argument("--controller", default="{}", help="JSON overrides of the node's parameters")
    args = ap.parse_args()
    ctrl = json.loads(args.controller)
    if args.check == "substeps":
        for n, (wins, sat) in substep_table(args.duration or 4.0, ctrl).items():
            print(
                f"substeps {n}: max|e1| per 0.5 s "
                + " ".join(f"{w:.3f}" for w in wins)
                + f" cm; saturated {sat:.2f}"
            )
    elif args.check == "plant":
        d = args.duration or 60.0
        r = plant_probe(d, ctrl, args.regulator_time_constant, args.friction_scale)
        print(
            f"regulator time constant {args.regulator_time_constant:g} s, Coulomb friction "
            f"x{args.friction_scale:g}, gains unchanged"
        )
        for w, off, on in zip((5.0, 10.0, d), r[False], r[True], strict=True):
            change = 100.0 * (on / off - 1.0)
            print(f"  M_e first {w:g} s: {off:.5f} without, {on:.5f} with, {change:+.1f} %")
    else:
        r = learning_signal(args.duration or 20.0, ctrl, {"physics_substeps": args.substeps})
        print(json.dumps(r, indent=1))


if __name__ == "__main__":
    main()
