"""Chapter 3 results from a run: M_e, M_u (3.19)-(3.20), tracking error, Figs. 3.4-3.9.

Everything is computed from the controller's in-process log (one record per control cycle,
signals in the rig's units: cm, psi), so a report made later from the bag equals the summary
printed by the run that wrote it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rig_common.core import signals
from rig_common.core.signals import SignalLog, count_gaps

STATE_TOPIC = "/nn_rise_controller/state"
WINDOWS_S = (5.0, 10.0, 60.0)  # Tables 3.1-3.3
SETTLED_AFTER_S = 5.0  # Fig. 3.8: within +-0.3 cm in under 5 s
# Tables 3.1-3.3 of the dissertation: (M_e without, M_e with, M_u without, M_u with).
DISSERTATION = {
    5.0: (13.14042, 8.06437, 54808.85, 52331.17),
    10.0: (27.32518, 9.19339, 148143.52, 138589.19),
    60.0: (145.51935, 17.7180, 1.0463e6, 1.0301e6),
}


def load_signals(bag_dir: Path, topic: str = STATE_TOPIC) -> SignalLog:
    return signals.load_signals(bag_dir, topic)


def measures(log: SignalLog, windows=WINDOWS_S) -> dict[float, tuple[float, float]]:
    """(M_e, M_u) of (3.19)-(3.20) over [0, T] for each T, from the recorded e_1 and u.

    Left rectangles: the cycle at t_k holds for its period t_(k+1) - t_k (the last one for the
    median period), as the controller accumulates them; its own M_e, M_u signals agree. A window
    longer than the recording is left out.
    """
    t = log.t
    dt = np.diff(t)
    dt = np.append(dt, np.median(dt) if len(dt) else 0.0)
    e2 = np.sum(log.group("e1_cm") ** 2, axis=1) * dt
    u2 = np.sum(log.group("u_psi") ** 2, axis=1) * dt
    out = {}
    for T in windows:
        if t[-1] + dt[-1] < T - 1e-9:
            continue
        m = t < T - 1e-9
        out[T] = (float(e2[m].sum()), float(u2[m].sum()))
    return out


def change_pct(before: float, after: float) -> float:
    """Percentage change of a measure from `before` to `after` (negative: a cut)."""
    return 100.0 * (after - before) / before


def network_enabled(log: SignalLog) -> bool:
    """Whether the network was on: its weights leave zero at the first update when it is."""
    return bool(np.any(log.group("norm_W") > 0.0))


@dataclass(frozen=True)
class Chapter3Summary:
    network: bool
    sim_time_s: float
    cycles: int
    cycle_gaps: int
    measures: dict  # window s -> (M_e cm^2 s, M_u psi^2 s)
    max_abs_error_after_5s_cm: float
    max_abs_error_after_5s_per_actuator_cm: tuple[float, ...]
    rms_error_after_5s_cm: float
    pressure_range_psi: tuple[float, float]
    max_norm_W: float
    max_norm_V: float
    final_norm_W: float
    final_norm_V: float

    def text(self, wall_time_s: float | None = None) -> str:
        tag = "with" if self.network else "without"
        lines = [
            f"chapter 3, OCTARM, RISE feedback {tag} the neural network",
            f"  control cycles logged      {self.cycles} over {self.sim_time_s:.3f} s of sim time,"
            f" {self.cycle_gaps} gaps",
        ]
        for T, (me, mu) in self.measures.items():
            ref = DISSERTATION.get(T)
            k = 1 if self.network else 0
            refs = f"  (dissertation {ref[k]:.4g}, {ref[2 + k]:.4g})" if ref else ""
            lines.append(f"  first {T:4.0f} s: M_e {me:10.4f} cm^2 s, M_u {mu:12.5g} psi^2 s{refs}")
        lines += [
            f"  tracking error after 5 s   max |e_1| {self.max_abs_error_after_5s_cm:.3f} cm, "
            f"RMS {self.rms_error_after_5s_cm:.3f} cm  (dissertation, with network: +-0.3 cm)",
            f"  commanded pressure         {self.pressure_range_psi[0]:.2f} .. "
            f"{self.pressure_range_psi[1]:.2f} psi",
            f"  weight norms               max ||W|| {self.max_norm_W:.4g}, max ||V|| "
            f"{self.max_norm_V:.4g} (final {self.final_norm_W:.4g}, {self.final_norm_V:.4g})",
        ]
        if wall_time_s:
            lines.append(
                f"  run time                   {wall_time_s:.1f} s wall for {self.sim_time_s:.1f} s"
                f" sim ({self.sim_time_s / wall_time_s:.2f}x real time)"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["measures"] = {f"{k:g}": list(v) for k, v in self.measures.items()}
        return d


def summarize(log: SignalLog) -> Chapter3Summary:
    t = log.t
    e = log.group("e1_cm")
    late = t >= SETTLED_AFTER_S
    if not late.any():
        late = t >= t[-1] / 2
    per = np.abs(e[late]).max(axis=0)
    p = log.group("p_cmd_psi")
    nw, nv = log.group("norm_W")[:, 0], log.group("norm_V")[:, 0]
    return Chapter3Summary(
        network=network_enabled(log),
        sim_time_s=float(t[-1]),
        cycles=len(t),
        cycle_gaps=count_gaps(log.stamps_ns),
        measures=measures(log),
        max_abs_error_after_5s_cm=float(per.max()),
        max_abs_error_after_5s_per_actuator_cm=tuple(float(v) for v in per),
        rms_error_after_5s_cm=float(np.sqrt(np.mean(e[late] ** 2))),
        pressure_range_psi=(float(p.min()), float(p.max())),
        max_norm_W=float(nw.max()),
        max_norm_V=float(nv.max()),
        final_norm_W=float(nw[-1]),
        final_norm_V=float(nv[-1]),
    )


def figures(log: SignalLog, out_dir: Path, numbers: tuple[str, str, str] | None = None):
    """Figs. 3.4-3.6 (network off) or 3.7-3.9 (on): lengths, errors, pressures (3x3 grids)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    on = network_enabled(log)
    if numbers is None:
        numbers = ("3_7", "3_8", "3_9") if on else ("3_4", "3_5", "3_6")
    tag = "with" if on else "without"
    out_dir.mkdir(parents=True, exist_ok=True)
    t = log.t
    q, qd = log.group("q_cm"), log.group("q_d_cm")
    e, p = log.group("e1_cm"), log.group("p_cmd_psi")
    paths = []

    def grid(title: str, ylabel: str, plot, name: str) -> None:
        fig, axes = plt.subplots(3, 3, sharex=True, figsize=(11, 7.5))
        for i in range(9):
            ax = axes[i // 3, i % 3]
            plot(ax, i)
            ax.set_title(f"section {i // 3 + 1}, actuator {i % 3 + 1}", fontsize=9)
            ax.grid(True, lw=0.3)
            if i % 3 == 0:
                ax.set_ylabel(ylabel)
            if i // 3 == 2:
                ax.set_xlabel("time [s]")
        fig.suptitle(title)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)

    def lengths(ax, i):
        ax.plot(t, q[:, i], lw=1.0, label="actual")
        ax.plot(t, qd[:, i], "--", lw=1.0, label="desired")
        if i == 0:
            ax.legend(fontsize=7)

    def errors(ax, i):
        ax.plot(t, e[:, i], lw=0.8)
        ax.axhline(0.3, ls=":", color="k", lw=0.6)
        ax.axhline(-0.3, ls=":", color="k", lw=0.6)
        ax.set_ylim(-1.5, 1.5)

    def pressures(ax, i):
        ax.plot(t, p[:, i], lw=0.8)
        ax.set_ylim(-5, 135)

    n1, n2, n3 = numbers
    grid(
        f"Fig. {n1.replace('_', '.')}: actual and desired lengths, {tag} network",
        "[cm]",
        lengths,
        f"fig{n1}_lengths.png",
    )
    grid(
        f"Fig. {n2.replace('_', '.')}: tracking error e_1, {tag} network",
        "[cm]",
        errors,
        f"fig{n2}_tracking_error.png",
    )
    grid(
        f"Fig. {n3.replace('_', '.')}: control pressure, {tag} network",
        "[psi]",
        pressures,
        f"fig{n3}_pressure.png",
    )
    return paths


def report(run_dir: Path, wall_time: float | None = None):
    """The experiment's report function (see rig_common.core.experiments.Experiment.report)."""
    from rig_common.core.experiment_spec import Report

    log = load_signals(Path(run_dir) / "nn_rise_controller")
    summary = summarize(log)
    figs = figures(log, Path(run_dir) / "figures")
    return Report(summary.text(wall_time), summary.as_dict(), tuple(figs))
