# chapter4_grasp_one_node: chapter 4 whole-arm grasp of a cylinder with the 3-link WAM (Figs. 4.3-4.6), planner and joint controller in one node
# Generated from the nodes' parameter tables by `rig config --write`; edit the
# tables or the experiment (its chapter's *_experiment.py), not this file.
bag_recorder:
  ros__parameters:
    topics: [/joint_states, /end_effector_pose, /effort_commands, /desired_joint_trajectory, /contact_truth,
      /grasp_planner/state, /rise_joint_controller/state, /parameter_events, /diagnostics]
    output: bag
    depth: 5000
    flush_period: 0.5
    max_bag_duration: 600.0
    stall_timeout: 3.0
    max_bag_size: 0
    experiment: chapter4_grasp
grasp_controller:
  ros__parameters:
    control_rate: 1000.0
    timing_mode: realtime
    feedback: desired
    K_e: [800.0, 800.0]
    k_n: 1.0
    k_m: 100.0
    k_h: [0.001, 0.01, 0.01, 0.05, 8.5, 8.0]
    alpha: [3.0, 3.0, 3.0, 3.0, 5.0, 5.0]
    repulsion: {radius: 0.16}
    object:
      center: [0.307, -0.117]
    field: {radius: 0.29, k0: 0.1, c0: 0.1, mu0: 20.0, eps0: 0.005}
    saturation: [0.1, 0.1, 0.05]
    filter: {epsilon: 0.01, kappa: 500.0}
    stop: {eta0: 0.0, mode: freeze}
    contact: {stop: true, squeeze: 0.001}
    stale_timeout: 0.05
    realtime: {trigger: measurement}
    state_rate: 100.0
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
    K_s: [16.0, 9.0, 6.0]
    Gamma: [5.0, 5.0, 2.0]
    gamma_1: [1.0, 1.0, 1.0]
    gamma_2: [2.0, 2.0, 2.0]
    torque_limit: [84.2, 26.8, 6.9]
    anti_windup: true
    network: {enabled: false, hidden: 10, gamma_w: 1.0, gamma_v: 1.0, alpha_w: 0.001, alpha_v: 0.001,
      sat: 1.0, dirty_epsilon: 0.01}
    velocity_filter: {cutoff_hz: 200.0}
    planner: {every: 4}
wam_bridge:
  ros__parameters:
    configuration: wam_planar3
    timing_mode: realtime
    physics_rate: 1000.0
    initial_positions: [-0.13962634015954634, 0.7993607974134029, 0.5410520681182421]
    duration: 36.0
    command_timeout: 0.1
    command_max_hold: 0.0
    realtime: {hold_until_command: true}
    lockstep: {step_timeout: 1.0}
    start: {wait_for_subscribers: 1, timeout: 60.0}
    publish_every: {joint_states: 1, end_effector_pose: 1, contact_truth: 1, commands: 1}
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
    camera: {rate: 100.0, noise_std: 0.0, delay: 0.0, seed: 0}
    object:
      enabled: true
      center: [0.307, -0.117]
      radius: 0.12
      friction: 0.5
