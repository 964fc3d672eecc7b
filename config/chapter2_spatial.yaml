# chapter2_spatial: chapter 2 quaternion task-space adaptive control in 6 DOF, wam7 with J3 locked
# Generated from the nodes' parameter tables by `rig config --write`; edit the
# tables or the experiment (its chapter's *_experiment.py), not this file.
bag_recorder:
  ros__parameters:
    topics: [/joint_states, /end_effector_pose, /effort_commands, /spatial_task_space_controller/state,
      /parameter_events, /diagnostics]
    output: bag
    depth: 5000
    flush_period: 0.5
    max_bag_duration: 600.0
    stall_timeout: 3.0
    max_bag_size: 0
    experiment: chapter2_spatial
spatial_task_space_controller:
  ros__parameters:
    control_rate: 1000.0
    timing_mode: realtime
    realtime: {trigger: measurement}
    k1: [8.0, 8.0, 8.0]
    k2: [8.0, 8.0, 8.0]
    kr: [80.0, 80.0, 30.0, 1.0, 1.0, 0.15]
    gamma1: [100.0, 100.0, 100.0, 100.0, 100.0]
    gamma2: {inertial: 0.5, products: 0.05, per_length: 0.1, friction: 0.5}
    phi_j_initial: [0.4125, 0.03375, -0.03375, 0.225, 0.045]
    phi_j_lower: [0.275, 0.0225, -0.0675, 0.15, 0.03]
    phi_j_upper: [0.825, 0.0675, -0.0225, 0.45, 0.09]
    initial_model: {mass_scale: 0.7, com_scale: 1.3, inertia_scale: 0.5, armature_scale: 0.5, friction_scale: 0.0}
    trajectory:
      center: [0.597885, -0.1, 0.548302]
      radius: 0.1
      omega: 1.0
      axis_u: [0.0, 1.0, 0.0]
      axis_v: [0.5, 0.0, 0.866025]
      orientation0: [0.0292, 0.0, -0.999574, 0.0]
      nod_axis1: [1.0, 0.0, 0.0]
      nod_axis2: [0.0, 1.0, 0.0]
      nod_amplitude: [0.2, 0.15]
      nod_rate: [0.5, 0.3]
    lock: {kp: 3000.0, kd: 30.0}
    adaptation_hold: {max_age: 0.0025}
    velocity_filter: {cutoff_hz: 200.0}
    stale_timeout: 0.05
    state_rate: 100.0
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
wam_bridge:
  ros__parameters:
    configuration: wam7
    timing_mode: realtime
    physics_rate: 1000.0
    initial_positions: [0.0, 0.6, 0.0, 1.7, 0.0, 0.9, 0.0]
    duration: 40.0
    command_timeout: 0.1
    command_max_hold: 0.0
    realtime: {hold_until_command: true}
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
