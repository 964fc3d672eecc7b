# chapter2_planar: chapter 2 task-space adaptive control of the planar 2-link WAM (Figs. 2.8-2.12)
# Generated from the nodes' parameter tables by `rig config --write`; edit the
# tables or the experiment (its chapter's *_experiment.py), not this file.
bag_recorder:
  ros__parameters:
    topics: [/joint_states, /end_effector_pose, /effort_commands, /task_space_controller/state, /parameter_events,
      /diagnostics]
    output: bag
    depth: 5000
    flush_period: 0.5
    max_bag_duration: 600.0
    stall_timeout: 3.0
    max_bag_size: 0
    experiment: chapter2_planar
task_space_controller:
  ros__parameters:
    control_rate: 1000.0
    timing_mode: realtime
    realtime: {trigger: measurement}
    k1: [2.5, 2.0]
    kr: [80.0, 40.0]
    gamma1: [8.0, 1.0]
    gamma2: [20.0, 45.0, 10.0, 500.0, 1.0, 3.0, 8.0, 15.0, 20.0, 5.0, 500.0, 25.0, 20.0, 20.0]
    adaptation_hold: {max_age: 0.0025}
    start:
      positions: [0.05759586531581287, 0.7871434926494426]
      tolerance: 0.005
      max_speed: 0.02
    homing:
      kp: [100.0, 30.0]
      kd: [20.0, 5.0]
    phi_j_initial: [0.42, 0.22]
    phi_j_lower: [0.1, 0.1]
    phi_j_upper: [1.0, 1.0]
    phi_y_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    trajectory:
      center: [0.55, 0.25]
      radius: 0.2
      omega: 2.0
    velocity_filter: {cutoff_hz: 200.0}
    stale_timeout: 0.05
    safety: {max_tracking_error: 0.1, max_torque: 1000.0}
    state_rate: 100.0
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
wam_bridge:
  ros__parameters:
    configuration: wam_planar2
    timing_mode: realtime
    physics_rate: 1000.0
    initial_positions: [0.05759586531581287, 0.7871434926494426]
    duration: 40.0
    command_timeout: 0.1
    command_max_hold: 0.005
    realtime: {hold_until_command: false}
    lockstep: {step_timeout: 1.0}
    start: {wait_for_subscribers: 1, timeout: 60.0}
    publish_every: {joint_states: 1, end_effector_pose: 1, contact_truth: 1, commands: 1}
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
    camera: {rate: 0.0, noise_std: 0.0, delay: 0.0, seed: 0}
    object:
      enabled: false
      center: [0.307, -0.117]
      radius: 0.12
      friction: 0.5
