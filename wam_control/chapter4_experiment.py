"""The chapter 4 whole-arm grasp as a node graph: recorder, planner, joint controller, bridge.

Graph (lockstep): the bridge publishes joint state k (and contact_truth k); grasp_planner
computes the desired trajectory of step k from it and publishes desired_joint_trajectory
(trajectory_msgs/JointTrajectory, one point: q_d, q_d_dot, q_d_ddot, stamped k; transient-local so
that step 0 survives late matching); rise_joint_controller computes step k once it holds both
joint state k and desired k, and publishes effort_commands; the bridge applies it and steps.
wam_control.chapter4_headless runs the same cycles in the same order (a test checks bit-equality).

Readings and choices where the dissertation is silent or inconsistent (the defaults of the
parameter tables; the dissertation's gains everywhere it gives them):

- Frame: the plane D of robot_models/wam_model.py (x_D = x_W, y_D = 0.346 m - z_W, origin at the
  shoulder); dissertation angles q1 = 90 deg - J2, q2 = J4, q3 = J6 (reports only). The planner
  runs in WAM joint angles (the map is affine, (4.5)-(4.29) are covariant under it).
- Kinematics: the simulated WAM's own chain with its 0.045 m elbow offsets (see
  robot_models/README_wam.md); the start point is 35 mm from the printed one, q(0) is the
  printed one.
- Points of (4.34): X1 = mid link 1, X2 = elbow, X3 = mid link 2, X4 = wrist, X5 = mid link 3,
  X6 = end effector (k_h, alpha in pairs per link; the last two are the third link's).
- feedback = "desired": (4.9) is evaluated at the planner's own joint position (the filter's
  integrator state), the kinematic loop of (4.14)-(4.16) that Theorem 1 analyses; Remark 6 says
  the actual joints are not shown to follow it. "measured" (kinematics at the measured q) is a
  parameter; with K_e = 800 it closes a loop through the arm that runs away as soon as a link
  is blocked (by the object or a joint limit).
- Velocity field radius 0.29 m (r_0 of (4.36); the text gives the object's 0.12 m and the
  repulsion's 0.16 m only). The links are straight: with links 2 and 3 on the augmented circle
  (axis 0.16 m from the centre) the end effector is at least 0.278 m from the centre (checked
  over all poses), so a field that draws it onto a circle of 0.16 m (or 0.12 m) can never end
  with links 2 and 3 on the object; it draws link 3's tip onto the cylinder and the arm curls
  past it. 0.29 m is where the end effector is in the full wrap, all three links tangent to
  r_0 (grasp_planner.wrap_contour_radius: 0.2897 m, at J = (35.3, 130.9, 18.5) deg): circling
  there, the end effector pulls the arm around the object.
- Contact (contact.stop, grasp_planner.planner_rates): the planner knows the geometry (the
  chain, X_c, r_0), so it knows when a link's axis has reached r_0 in its own plan. Such a link
  is not driven further in: the saturated rate is projected onto an opening gap (link 1: J2 is
  held; link 3: J6 rolls it along the surface while J4 still curls). This is what Remark 4 says
  the self-motion guarantees (beta_i > 0 for all t) and, with the printed gains, does not: the
  repulsion h = k_h exp(-alpha beta^2) has zero slope at the surface, reverses inside, and its
  printed weights on link 1 (0.001, 0.01) are negligible against link 3's (8.5, 8), so link 1
  was swept 30-160 mm into the object in the plan and the blocked J2 ran 3-75 deg behind q_d.
  contact.squeeze = 1 mm: a link counts as on the object 1 mm inside r_0, so that the plan
  presses it on (the grip; the RISE integral then builds up the normal force).
- Saturation (4.27): xi_min = xi_max = (0.1, 0.1, 0.05) rad/s (not given). With the printed gains
  the self-motion term U_m of (4.17) is 10^3-10^4 rad/s, so (4.27) is always active.
- Stop rule: the grasp is complete when all three links are on the object (contact.stop:
  "when all possible slack is removed, the manipulator's body makes contact with the object,
  hence completing the whole arm grasp"); then X_d_dot := 0 and the trajectory generation
  stops (Remark 7). ||beta|| <= eta0 is kept with eta0 = 0 (off): the printed 0.01 cannot be
  reached by this arm (the elbow X2 is at least 0.5518 - 0.3285 m from the centre, 0.3285 m =
  |X_c|, so beta_2 >= 0.0244 m^2 in every pose), and ||beta|| is not smallest at the wrap (0.093
  there, 0.078 on the way), so no threshold fires at the wrap and only there; Remark 7 says it
  is specific to the grasp configuration. stop.mode = "freeze": once it fires, the generation
  of the desired trajectory stops (Remark 7): the filter's input is zero and its leaky
  integrator holds its state (the leak epsilon = 0.01 1/s is switched off), so q_d settles on
  the last plan and stays there.
  With the leak left on, q_d drifted back towards q(0) (14 % of the travel in 15 s) and pulled
  the arm off the object: only link 1 stayed in contact. As printed
  ("task": only X_d_dot := 0) the saturated self-motion of (4.17) goes on and swings the arm
  out of the wrap (link 1 into the object); "task" and "hold" (X_d := X_6 as well) are kept as
  choices of the parameter.
- Circulation: as printed, counter-clockwise in D's (x_D, y_D) axes. The end effector starts at
  -85 deg about the centre and ends the wrap at +62 deg: the other way round it would have to
  pass between the shoulder and the object.
- Network (Remark 5): rise_joint_controller network.enabled; input [1, q_d, q_d_dot, q_d_ddot].
"""

from dataclasses import replace

from rig_common.core.experiment_spec import RECORDER, Experiment, NodeEntry
from wam_control import chapter4_hooks as hooks
from wam_control.chapter4_headless import CHAPTER4_BRIDGE

DURATION_S = 36.0  # s of sim time: the grasp (stop rule ~30.7 s), the settling of the arm


def _recorder(experiment: str) -> NodeEntry:
    return NodeEntry(
        "bag_recorder",
        RECORDER,
        "rig_common.ros.recorder_node:RECORDER_PARAMS",
        {
            "topics": (
                "/joint_states",
                "/end_effector_pose",
                "/effort_commands",
                "/desired_joint_trajectory",
                "/contact_truth",
                "/grasp_planner/state",
                "/rise_joint_controller/state",
                "/parameter_events",
                "/diagnostics",
            ),
            "experiment": experiment,
        },
    )


BRIDGE = NodeEntry(
    "wam_bridge",
    "sim_bridge.wam_bridge_node",
    "sim_bridge.wam_bridge_params:WAM_BRIDGE_PARAMS",
    {**CHAPTER4_BRIDGE, "duration": DURATION_S},
    sim_time_in_lockstep=False,
    log_in_process=True,  # every joint state, whatever the recorder keeps
)

CHAPTER4 = Experiment(
    name="chapter4_grasp",
    description="chapter 4 whole-arm grasp of a cylinder with the 3-link WAM (Figs. 4.3-4.6)",
    nodes=(
        _recorder("chapter4_grasp"),
        NodeEntry(
            "grasp_planner",
            "wam_control.grasp_planner_node",
            "wam_control.grasp_planner_params:GRASP_PLANNER_PARAMS",
            log_in_process=True,
        ),
        NodeEntry(
            "rise_joint_controller",
            "wam_control.rise_joint_node",
            "wam_control.rise_joint_params:RISE_JOINT_PARAMS",
            log_in_process=True,
        ),
        BRIDGE,
    ),
    main_node="wam_bridge",
    physics="wam_planar3_object",
    duration=DURATION_S,
    report=hooks.report,
    aliases=("chapter4",),
    headless=hooks.headless,
    core_benchmark=hooks.core_cycle_times,
    realtime_cores=1.90,  # three 1 kHz loops
    realtime_cores_in_loop=0.78,
    lighter_layout="chapter4_one_node",
    sweep_point=hooks.sweep_point,
    sweep_node="rise_joint_controller",
    sweep_metric="max_joint_error_deg",
)

# The same experiment with planner and joint controller in one node, as on the rig (one
# program; wam_control/grasp_controller_node.py), and the plan at a quarter of the control rate
# (planner.every = 4; the joint controller at 1 kHz): with both, its real-time graph fits this
# 2-core machine (docs/performance.md). In lockstep it equals the headless run with the same
# plan rate to the last bit, and with planner.every = 1 the two-node graph.
PLAN_EVERY = 4
CHAPTER4_ONE_NODE = replace(
    CHAPTER4,
    name="chapter4_grasp_one_node",
    description=CHAPTER4.description + ", planner and joint controller in one node",
    nodes=(
        _recorder("chapter4_grasp"),
        NodeEntry(
            "grasp_controller",
            "wam_control.grasp_controller_node",
            "wam_control.grasp_controller_params:GRASP_CONTROLLER_PARAMS",
            {"planner.every": PLAN_EVERY},
            log_in_process=True,
        ),
        BRIDGE,
    ),
    aliases=("chapter4_one_node",),
    realtime_cores=1.72,
    realtime_cores_in_loop=0.69,
    lighter_layout="",
    sweep_node="grasp_controller",
)
