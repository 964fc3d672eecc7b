"""Chapter 2 in 6 DOF: summary metrics and figures from a run's controller log.

Computed from the controller's in-process log (one record per control cycle), so a report made
later from the bag equals the summary printed by the run that wrote it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from robot_models import wam_model
from wam_control import quaternion
from wam_control.chapter2_report import SignalLog, count_gaps, load_signals
from wam_control.spatial_structure import FREE, KINEMATIC_NAMES, LOCKED_JOINT, WAM6

NODE_NAME = "spatial_task_space_controller"
STATE_TOPIC = f"/{NODE_NAME}/state"
CONVERGED_AFTER_S = 10.0
END_WINDOW_S = 2.0 * np.pi  # one revolution of the default circle (1 rad/s)


@dataclass(frozen=True)
class SpatialSummary:
    sim_time_s: float
    cycles: int
    cycle_gaps: int
    max_position_error_after_10s_mm: float
    rms_position_error_after_10s_mm: float
    max_orientation_error_after_10s_deg: float
    max_position_error_end_mm: float
    max_orientation_error_end_deg: float
    max_position_error_first_10s_mm: float
    max_orientation_error_first_10s_deg: float
    final_length_estimates_m: tuple[float, ...]
    true_lengths_m: tuple[float, ...]
    max_abs_torque_nm: tuple[float, ...]
    torque_limits_nm: tuple[float, ...]
    max_torque_fraction_of_limit: float
    max_locked_joint_deviation_rad: float
    min_joint_limit_margin_rad: float

    def text(self, wall_time_s: float | None = None) -> str:
        est = ", ".join(
            f"{n} {v:.4f} ({t:.3f})"
            for n, v, t in zip(
                KINEMATIC_NAMES, self.final_length_estimates_m, self.true_lengths_m, strict=True
            )
        )
        tau = ", ".join(
            f"J{i + 1} {a:.2f}/{lim:.2f}"
            for i, (a, lim) in enumerate(
                zip(self.max_abs_torque_nm, self.torque_limits_nm, strict=True)
            )
        )
        lines = [
            "chapter 2, 6 DOF (wam7, J3 locked), quaternion task-space adaptive control",
            f"  control cycles logged      {self.cycles} over {self.sim_time_s:.3f} s of sim time,"
            f" {self.cycle_gaps} gaps",
            f"  first 10 s                 max |e_p| {self.max_position_error_first_10s_mm:.3f} mm,"
            f" max orientation error {self.max_orientation_error_first_10s_deg:.3f} deg",
            f"  after 10 s                 max |e_p| {self.max_position_error_after_10s_mm:.3f} mm"
            f" (RMS {self.rms_position_error_after_10s_mm:.3f} mm), max orientation error "
            f"{self.max_orientation_error_after_10s_deg:.4f} deg",
            f"  last {END_WINDOW_S:.2f} s (1 rev.)    max |e_p| "
            f"{self.max_position_error_end_mm:.3f} mm, max orientation error "
            f"{self.max_orientation_error_end_deg:.4f} deg",
            f"  lengths (true) [m]         {est}",
            f"  max |torque| / limit [N m] {tau}",
            f"  torque use                 {100 * self.max_torque_fraction_of_limit:.1f} % of the "
            "continuous limit at most",
            f"  J3 lock, joint margin      max |theta_3| {self.max_locked_joint_deviation_rad:.2e}"
            f" rad, closest joint limit {self.min_joint_limit_margin_rad:.3f} rad",
        ]
        if wall_time_s:
            lines.append(
                f"  run time                   {wall_time_s:.1f} s wall for {self.sim_time_s:.1f} s"
                f" sim ({self.sim_time_s / wall_time_s:.2f}x real time)"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return asdict(self)


def _window(t: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return mask if mask.any() else t >= t[-1] / 2


def summarize(log: SignalLog) -> SpatialSummary:
    t = log.t
    e = 1e3 * np.linalg.norm(log.group("e_p"), axis=1)
    ang = np.degrees(quaternion.error_angle(log.group("e_q")[:, 0]))
    late = _window(t, t >= CONVERGED_AFTER_S)
    early = t < CONVERGED_AFTER_S
    end = t >= t[-1] - END_WINDOW_S
    tau = np.abs(log.group("tau")).max(axis=0)
    limits = np.array(wam_model.TORQUE_LIMITS)
    theta = log.group("theta")
    margin = np.minimum(
        theta[:, list(FREE)] - np.array(wam_model.JOINT_LOWER)[list(FREE)],
        np.array(wam_model.JOINT_UPPER)[list(FREE)] - theta[:, list(FREE)],
    )
    return SpatialSummary(
        sim_time_s=float(t[-1]),
        cycles=len(t),
        cycle_gaps=count_gaps(log.stamps_ns),
        max_position_error_after_10s_mm=float(e[late].max()),
        rms_position_error_after_10s_mm=float(np.sqrt(np.mean(e[late] ** 2))),
        max_orientation_error_after_10s_deg=float(ang[late].max()),
        max_position_error_end_mm=float(e[end].max()),
        max_orientation_error_end_deg=float(ang[end].max()),
        max_position_error_first_10s_mm=float(e[early].max()),
        max_orientation_error_first_10s_deg=float(ang[early].max()),
        final_length_estimates_m=tuple(float(v) for v in log.group("phi_j_hat")[-1]),
        true_lengths_m=tuple(float(v) for v in WAM6.phi_j()),
        max_abs_torque_nm=tuple(float(v) for v in tau),
        torque_limits_nm=tuple(float(v) for v in limits),
        max_torque_fraction_of_limit=float((tau / limits).max()),
        max_locked_joint_deviation_rad=float(np.abs(theta[:, LOCKED_JOINT]).max()),
        min_joint_limit_margin_rad=float(margin.min()),
    )


def figures(log: SignalLog, out_dir: Path) -> list[Path]:
    """Path, position error, orientation error angle, estimates and torques as PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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

    last = t >= t[-1] - END_WINDOW_S
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*pd[last].T, "--", label="desired")
    ax.plot(*p[last].T, label="actual")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="tool path, last revolution")
    ax.legend()
    save(fig, "spatial_path.png")

    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(7, 7))
    for i, axis in enumerate("xyz"):
        axes[i].plot(t, 1e3 * e[:, i])
        axes[i].set(ylabel=f"e_{axis} [mm]")
        axes[i].grid(True)
    axes[3].semilogy(t, 1e3 * np.linalg.norm(e, axis=1))
    axes[3].set(ylabel="|e_p| [mm]", xlabel="time [s]")
    axes[3].grid(True)
    axes[0].set_title("position tracking error (2.16)")
    save(fig, "spatial_position_error.png")

    eq = log.group("e_q")
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    axes[0].semilogy(t, np.maximum(np.degrees(quaternion.error_angle(eq[:, 0])), 1e-6))
    axes[0].set(ylabel="angle of R_tilde [deg]", title="orientation error (2.19)-(2.22)")
    for i, axis in enumerate("xyz"):
        axes[1].plot(t, eq[:, 1 + i], label=f"e_v{axis}")
    axes[1].set(ylabel="e_v", xlabel="time [s]")
    axes[1].legend()
    for a in axes:
        a.grid(True)
    save(fig, "spatial_orientation_error.png")

    est = log.group("phi_j_hat")
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (name, true) in enumerate(zip(KINEMATIC_NAMES, WAM6.phi_j(), strict=True)):
        ax.plot(t, est[:, i] / true, label=name)
    ax.axhline(1.0, ls=":", color="k")
    ax.set(xlabel="time [s]", ylabel="estimate / true", title="kinematic estimates phi_j_hat")
    ax.legend()
    save(fig, "spatial_kinematic_estimates.png")

    phi = log.group("phi_y_hat")
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(t, phi - phi[0], lw=0.5)
    ax.set(
        xlabel="time [s]",
        title=f"dynamic estimates phi_y_hat - phi_y_hat(0): the {phi.shape[1]} "
        "inertial and friction ones (products not logged)",
    )
    save(fig, "spatial_dynamic_estimates.png")

    tau = log.group("tau")
    fig, axes = plt.subplots(7, 1, sharex=True, figsize=(7, 10))
    for i in range(7):
        axes[i].plot(t, tau[:, i])
        lim = wam_model.TORQUE_LIMITS[i]
        axes[i].axhline(lim, ls=":", color="r")
        axes[i].axhline(-lim, ls=":", color="r")
        axes[i].set(ylabel=f"tau_{i + 1}")
        axes[i].grid(True)
    axes[0].set_title("control torques [N m] (J3: lock servo), continuous limits dotted")
    axes[-1].set(xlabel="time [s]")
    save(fig, "spatial_torques.png")
    return paths


def report(run_dir: Path, wall_time: float | None = None):
    """The experiment's report function (see rig_common.core.experiments.Experiment.report)."""
    from rig_common.core.experiment_spec import Report

    log = load_signals(Path(run_dir) / NODE_NAME, topic=STATE_TOPIC)
    summary = summarize(log)
    figs = figures(log, Path(run_dir) / "figures")
    return Report(summary.text(wall_time), summary.as_dict(), tuple(figs))
