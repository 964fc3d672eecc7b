"""Chapter 2 results from a run's bags: summary metrics and Figs. 2.8-2.12 as PNGs.

Everything is computed from the controller's in-process log (one record per control cycle),
so a report made later from the bag equals the summary printed by the run that wrote it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rig_common.core import signals
from rig_common.core.signals import SignalLog, count_gaps
from wam_control.planar2_structure import phi_y_names

STATE_TOPIC = "/task_space_controller/state"
REVOLUTION_S = np.pi  # the circle's period at 2 rad/s
CONVERGED_AFTER_S = 10.0


def load_signals(bag_dir: Path, topic: str = STATE_TOPIC) -> SignalLog:
    return signals.load_signals(bag_dir, topic)


@dataclass(frozen=True)
class Chapter2Summary:
    sim_time_s: float
    cycles: int
    cycle_gaps: int
    max_abs_error_after_10s_mm: tuple[float, float]
    rms_error_after_10s_mm: float
    max_error_last_revolution_mm: float
    final_link_estimates_m: tuple[float, float]
    true_link_lengths_m: tuple[float, float]
    max_abs_torque_nm: tuple[float, float]

    def text(self, wall_time_s: float | None = None) -> str:
        ex, ey = self.max_abs_error_after_10s_mm
        l1, l2 = self.final_link_estimates_m
        t1, t2 = self.true_link_lengths_m
        lines = [
            "chapter 2, planar WAM, task-space adaptive control",
            f"  control cycles logged      {self.cycles} over {self.sim_time_s:.3f} s of sim time,"
            f" {self.cycle_gaps} gaps",
            f"  tracking error after 10 s  max |e_x| {ex:.3f} mm, max |e_y| {ey:.3f} mm, "
            f"RMS |e| {self.rms_error_after_10s_mm:.3f} mm  (dissertation: about +-2 mm)",
            f"  last revolution            max |e| {self.max_error_last_revolution_mm:.3f} mm",
            f"  link lengths               l1_hat {l1:.4f} m (true {t1:.3f}), "
            f"l2_hat {l2:.4f} m (true {t2:.3f})",
            f"  max |torque|               {self.max_abs_torque_nm[0]:.2f}, "
            f"{self.max_abs_torque_nm[1]:.2f} N m",
        ]
        if wall_time_s:
            lines.append(
                f"  run time                   {wall_time_s:.1f} s wall for {self.sim_time_s:.1f} s"
                f" sim ({self.sim_time_s / wall_time_s:.2f}x real time)"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return asdict(self)


def summarize(log: SignalLog) -> Chapter2Summary:
    t = log.t
    e = log.group("e_p")
    late = t >= CONVERGED_AFTER_S
    if not late.any():
        late = t >= t[-1] / 2
    last_rev = t >= t[-1] - REVOLUTION_S
    norm = np.linalg.norm(e, axis=1)
    est = log.group("phi_j_hat")[-1]
    from robot_models.wam_model import planar2_true_parameters

    truth = planar2_true_parameters()
    return Chapter2Summary(
        sim_time_s=float(t[-1]),
        cycles=len(t),
        cycle_gaps=count_gaps(log.stamps_ns),
        max_abs_error_after_10s_mm=tuple(float(v) for v in 1e3 * np.abs(e[late]).max(axis=0)),
        rms_error_after_10s_mm=float(1e3 * np.sqrt(np.mean(norm[late] ** 2))),
        max_error_last_revolution_mm=float(1e3 * norm[last_rev].max()),
        final_link_estimates_m=(float(est[0]), float(est[1])),
        true_link_lengths_m=(float(truth.l1), float(truth.l2)),
        max_abs_torque_nm=tuple(float(v) for v in np.abs(log.group("tau")).max(axis=0)),
    )


def figures(log: SignalLog, out_dir: Path) -> list[Path]:
    """Figs. 2.8-2.12 of the dissertation, from the log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robot_models.wam_model import planar2_true_parameters

    out_dir.mkdir(parents=True, exist_ok=True)
    t = log.t
    p, pd, e = log.group("p"), log.group("p_d"), log.group("e_p")
    paths = []

    def save(fig, name: str) -> None:
        path = out_dir / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    last = t >= t[-1] - REVOLUTION_S
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(pd[last, 0], pd[last, 1], "--", label="desired")
    ax.plot(p[last, 0], p[last, 1], label="actual")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Fig. 2.8: end-effector path, last revolution")
    ax.axis("equal")
    ax.legend()
    save(fig, "fig2_8_path.png")

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for i, axis in enumerate("xy"):
        axes[i].plot(t, 1e3 * e[:, i])
        axes[i].set(ylabel=f"e_{axis} [mm]")
        axes[i].grid(True)
    axes[0].set_title("Fig. 2.9: position tracking error")
    axes[1].set(xlabel="time [s]")
    save(fig, "fig2_9_tracking_error.png")

    truth = planar2_true_parameters()
    est = log.group("phi_j_hat")
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (name, true) in enumerate((("l1", truth.l1), ("l2", truth.l2))):
        (line,) = ax.plot(t, est[:, i], label=f"{name} estimate")
        ax.axhline(true, ls=":", color=line.get_color(), label=f"{name} true")
    ax.set(xlabel="time [s]", ylabel="[m]", title="Fig. 2.10: link length estimates")
    ax.legend()
    save(fig, "fig2_10_link_estimates.png")

    fig, ax = plt.subplots(figsize=(8, 5))
    phi = log.group("phi_y_hat")
    for i, name in enumerate(phi_y_names()):
        ax.plot(t, phi[:, i], label=name, lw=1)
    ax.set(xlabel="time [s]", title="Fig. 2.11: dynamic parameter estimates")
    ax.legend(fontsize=6, ncol=2)
    save(fig, "fig2_11_dynamic_estimates.png")

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    tau = log.group("tau")
    for i in range(2):
        axes[i].plot(t, tau[:, i])
        axes[i].set(ylabel=f"tau_{i + 1} [N m]")
        axes[i].grid(True)
    axes[0].set_title("Fig. 2.12: control torques")
    axes[1].set(xlabel="time [s]")
    save(fig, "fig2_12_torques.png")
    return paths


def report(run_dir: Path, wall_time: float | None = None):
    """The experiment's report function (see rig_common.core.experiments.Experiment.report)."""
    from rig_common.core.experiment_spec import Report

    log = load_signals(Path(run_dir) / "task_space_controller")
    summary = summarize(log)
    figs = figures(log, Path(run_dir) / "figures")
    return Report(summary.text(wall_time), summary.as_dict(), tuple(figs))
