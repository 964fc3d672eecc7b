# chapter3_octarm: chapter 3 neural-network + RISE control of the OCTARM (Tables 3.1-3.3)
# Generated from the nodes' parameter tables by `rig config --write`; edit the
# tables or the experiment (its chapter's *_experiment.py), not this file.
bag_recorder:
  ros__parameters:
    topics: [/joint_states, /pressure_commands, /nn_rise_controller/state, /parameter_events, /diagnostics]
    output: bag
    depth: 5000
    flush_period: 0.5
    max_bag_duration: 600.0
    stall_timeout: 3.0
    max_bag_size: 0
    experiment: chapter3_octarm
nn_rise_controller:
  ros__parameters:
    control_rate: 500.0
    timing_mode: realtime
    realtime: {trigger: measurement}
    ks: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    lambda_1: 8.0
    lambda_2: 3.0
    beta: [6.25, 6.25, 6.25, 6.25, 6.25, 6.25, 3.125, 3.125, 3.125]
    network: {enabled: true, hidden: 15, gamma_w: 10.0, gamma_v: 50.0, alpha_w: 0.001, alpha_v: 0.001,
      epsilon: 0.01, xi_min: 0.1, xi_max: 0.1}
    trajectory:
      l_min: [0.28, 0.265, 0.325]
      extension: [0.08, 0.07, 0.05]
      amplitude: 0.03
      omega_1: 0.09424777960769379
      rate: 0.5
    velocity_filter: {cutoff_hz: 150.0}
    velocity:
      source: filtered_difference
      observer: {k0: 60.0, k1: 50.0, k2: 900.0}
    pressure_max: 130.0
    stale_timeout: 0.05
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
octarm_bridge:
  ros__parameters:
    timing_mode: realtime
    physics_rate: 500.0
    physics_substeps: 1
    segments: 3
    regulator_time_constant: 0.01
    encoder_resolution: 0.0001
    regulator_delay: 0.0
    regulator_slew_rate: 0.0
    pressure_hysteresis: 6.0
    pressure_hysteresis_operators: 1
    pressure_hysteresis_relative: 0.0
    vent_resets_hysteresis: false
    encoder_noise: 5.0e-05
    encoder_seed: 0
    duration: 60.0
    command_timeout: 0.1
    command_max_hold: 0.0
    safe_pressure: 0.0
    lockstep: {step_timeout: 1.0}
    start: {wait_for_subscribers: 1, timeout: 60.0}
    publish_every: {joint_states: 1, commands: 1}
    log: {directory: '', flush_period: 0.5, split_period: 600.0}
