"""Chapter 4 results from a run's bags: the grasp summary and Figs. 4.3-4.6 as PNGs.

The planner's and the joint controller's in-process logs (one record per cycle) and the
contact ground truth (/contact_truth) from the bridge's own log, which has every message it
published (the recording's, a DDS subscriber's, can lack some; runs older than that log's
contacts use the recording). Angles in the report are the dissertation's
(degrees; q1 = 90 deg - J2, q2 = J4, q3 = J6), everything else SI.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from robot_models import wam_model
from wam_control.chapter2_report import SignalLog, count_gaps, load_signals

PLANNER_TOPIC = "/grasp_planner/state"
CONTROLLER_TOPIC = "/rise_joint_controller/state"
CONTACT_TOPIC = "/contact_truth"
TWO_NODES = ("grasp_planner", "rise_joint_controller")  # the nodes that log those topics
ONE_NODE = "grasp_controller"  # or this one, both (wam_control/grasp_controller_node.py)
BRIDGE_NODE = "wam_bridge"  # its log has every /contact_truth it published
SETTLE_S = 2.0  # the "arm settles" window after the stop rule, for the final contact state
CONTACT_FORCE_N = 0.5  # a link counts as touching at the end above this mean normal force


def dissertation_degrees(q_wam: np.ndarray) -> np.ndarray:
    """(t, 3) WAM (J2, J4, J6) rad -> the dissertation's (q1, q2, q3) deg."""
    return np.degrees(np.apply_along_axis(wam_model.wam_to_planar3, -1, q_wam))


@dataclass(frozen=True)
class Chapter4Summary:
    sim_time_s: float
    cycles: int
    cycle_gaps: int
    stop_time_s: float | None  # time the stop rule fired (X_d_dot = 0), None if it did not
    min_beta_norm: float
    max_abs_joint_error_deg: tuple[float, float, float]
    max_joint_error_deg: float
    links_in_contact_at_end: tuple[str, ...]
    final_normal_force_n: tuple[float, float, float]
    peak_penetration_mm: float
    peak_normal_force_n: float
    max_abs_torque_nm: tuple[float, float, float]
    network: bool

    def text(self, wall_time_s: float | None = None) -> str:
        e = self.max_abs_joint_error_deg
        f = self.final_normal_force_n
        stop = "did not fire" if self.stop_time_s is None else f"fired at {self.stop_time_s:.3f} s"
        lines = [
            "chapter 4, whole-arm grasp, 3-link WAM, RISE joint control"
            + (" + chapter 3 network" if self.network else ""),
            f"  cycles logged              {self.cycles} over {self.sim_time_s:.3f} s of sim time,"
            f" {self.cycle_gaps} gaps",
            f"  stop rule (time to grasp)  {stop} (min ||beta|| {self.min_beta_norm:.4f} m^2)",
            f"  joint tracking error       max |e1| {e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f} deg "
            "(dissertation: within 3-4 deg)",
            f"  links in contact at end    {', '.join(self.links_in_contact_at_end) or 'none'}"
            f" (mean normal force {f[0]:.1f}, {f[1]:.1f}, {f[2]:.1f} N)",
            f"  peak penetration           {self.peak_penetration_mm:.3f} mm",
            f"  peak contact force         {self.peak_normal_force_n:.1f} N",
            f"  max |torque|               {self.max_abs_torque_nm[0]:.1f}, "
            f"{self.max_abs_torque_nm[1]:.1f}, {self.max_abs_torque_nm[2]:.1f} N m",
        ]
        if wall_time_s:
            lines.append(
                f"  run time                   {wall_time_s:.1f} s wall for {self.sim_time_s:.1f} s"
                f" sim ({self.sim_time_s / wall_time_s:.2f}x real time)"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return asdict(self)


def summarize(
    planner: SignalLog, controller: SignalLog, contacts: SignalLog, network: bool = False
) -> Chapter4Summary:
    t = controller.t
    stopped = planner.group("stopped")[:, 0] > 0.5
    stop_time = float(planner.t[np.argmax(stopped)]) if stopped.any() else None
    e1 = np.degrees(np.abs(controller.group("e1"))).max(axis=0)
    end = contacts.t >= contacts.t[-1] - SETTLE_S
    force_end = contacts.group("normal_force")[end].mean(axis=0)
    touching = contacts.group("in_contact")[end].mean(axis=0) > 0.5
    links = tuple(
        f"link {k + 1}" for k in range(3) if touching[k] and force_end[k] > CONTACT_FORCE_N
    )
    return Chapter4Summary(
        sim_time_s=float(t[-1]),
        cycles=len(t),
        cycle_gaps=count_gaps(controller.stamps_ns),
        stop_time_s=stop_time,
        min_beta_norm=float(planner.group("beta_norm").min()),
        max_abs_joint_error_deg=tuple(float(v) for v in e1),
        max_joint_error_deg=float(e1.max()),
        links_in_contact_at_end=links,
        final_normal_force_n=tuple(float(v) for v in force_end),
        peak_penetration_mm=float(1e3 * contacts.group("penetration").max()),
        peak_normal_force_n=float(contacts.group("normal_force").max()),
        max_abs_torque_nm=tuple(float(v) for v in np.abs(controller.group("tau")).max(axis=0)),
        network=network,
    )


def figures(
    planner: SignalLog, controller: SignalLog, contacts: SignalLog, out_dir: Path
) -> list[Path]:
    """Figs. 4.3-4.6 of the dissertation (and the contact ground truth), from the logs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, name: str) -> None:
        path = out_dir / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    t = controller.t
    q = dissertation_degrees(controller.group("q"))
    qd = dissertation_degrees(controller.group("q_d"))
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
    for i in range(3):
        axes[i].plot(t, qd[:, i], "--", label="desired")
        axes[i].plot(t, q[:, i], label="actual")
        axes[i].set(ylabel=f"q{i + 1} [deg]")
        axes[i].grid(True)
    axes[0].legend()
    axes[0].set_title("Fig. 4.3: desired and actual joint angles")
    axes[2].set(xlabel="time [s]")
    save(fig, "fig4_3_joint_angles.png")

    e1 = np.degrees(controller.group("e1")) * np.array([-1.0, 1.0, 1.0])  # dissertation signs
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    for i in range(3):
        axes[i].plot(t, e1[:, i])
        axes[i].set(ylabel=f"e1_{i + 1} [deg]")
        axes[i].grid(True)
    axes[0].set_title("Fig. 4.4: joint tracking error")
    axes[2].set(xlabel="time [s]")
    save(fig, "fig4_4_joint_error.png")

    tau = controller.group("tau")
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    for i, j in enumerate(("J2", "J4", "J6")):
        axes[i].plot(t, tau[:, i])
        axes[i].set(ylabel=f"tau {j} [N m]")
        axes[i].grid(True)
    axes[0].set_title("Fig. 4.5: joint control torques")
    axes[2].set(xlabel="time [s]")
    save(fig, "fig4_5_torques.png")

    from wam_control.grasp_planner import points_and_jacobians

    # Fig. 4.6: the six points of the actual arm (from the measured joint angles); the planned
    # arm (the planner's own joint position) at the end, dashed.
    q_meas = controller.group("q")
    X = np.array([points_and_jacobians(qk)[0] for qk in q_meas[::10]])
    X_plan_end = planner.group("X")[-1].reshape(6, 2)
    fig, ax = plt.subplots(figsize=(6, 6))
    labels = ("mid link 1", "elbow", "mid link 2", "wrist", "mid link 3", "end effector")
    for i in range(6):
        ax.plot(X[:, i, 0], X[:, i, 1], lw=1, label=f"X{i + 1} {labels[i]}")
    chain = np.vstack(([0.0, 0.0], X[-1][[1, 3, 5]]))
    ax.plot(chain[:, 0], chain[:, 1], "k-o", lw=2, label="arm at the end")
    plan = np.vstack(([0.0, 0.0], X_plan_end[[1, 3, 5]]))
    ax.plot(plan[:, 0], plan[:, 1], "k--", lw=1, label="planned arm at the end")
    center = np.array([0.307, -0.117])
    ax.add_patch(plt.Circle(center, 0.12, color="0.6", alpha=0.5))
    ax.add_patch(plt.Circle(center, 0.16, fill=False, ls=":", color="0.4"))
    ax.set(xlabel="x [m]", ylabel="y [m] (dissertation's y, down)", title="Fig. 4.6: paths")
    ax.axis("equal")
    ax.invert_yaxis()
    ax.legend(fontsize=7)
    save(fig, "fig4_6_paths.png")

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    tc = contacts.t
    for k in range(3):
        axes[0].plot(tc, contacts.group("normal_force")[:, k], label=f"link {k + 1}")
        axes[1].plot(tc, 1e3 * contacts.group("penetration")[:, k], label=f"link {k + 1}")
    axes[0].set(ylabel="normal force [N]", title="contact ground truth (not used in control)")
    axes[1].set(ylabel="penetration [mm]", xlabel="time [s]")
    axes[0].legend()
    save(fig, "contacts.png")
    return paths


def contact_source(run_dir: Path) -> Path:
    """The bag to read /contact_truth from: the bridge's own log where it has the topic,
    else the recording."""
    from rig_common.analysis.runs import has_topic

    log = run_dir / BRIDGE_NODE
    if (log / "metadata.yaml").is_file() and has_topic(log, CONTACT_TOPIC):
        return log
    return run_dir / "recording"


def report(run_dir: Path, wall_time: float | None = None):
    """The experiment's report function (see rig_common.core.experiments.Experiment.report)."""
    import yaml

    from rig_common.core.experiment_spec import Report

    run_dir = Path(run_dir)
    # Two-node layout: each node's log in its own directory; one node: both in grasp_controller's.
    one_node = (run_dir / ONE_NODE).is_dir()
    planner_node, controller_node = (ONE_NODE, ONE_NODE) if one_node else TWO_NODES
    planner = load_signals(run_dir / planner_node, PLANNER_TOPIC)
    controller = load_signals(run_dir / controller_node, CONTROLLER_TOPIC)
    contacts = load_signals(contact_source(run_dir), CONTACT_TOPIC)
    info = yaml.safe_load((run_dir / "run.yaml").read_text())
    overrides = info.get("overrides", {}).get(controller_node, {})
    network = bool(overrides.get("network.enabled", False))
    summary = summarize(planner, controller, contacts, network)
    figs = figures(planner, controller, contacts, run_dir / "figures")
    return Report(summary.text(wall_time), summary.as_dict(), tuple(figs))
