# ROS 2 params file for scenario 'paper_tuned'.
# Written by: auv-nn params --scenario paper_tuned
# Use: ros2 run auv_nn_control <node> --ros-args --params-file <this file>
plant:
  ros__parameters:
    vehicle: remus100_prestero_neutral
    eta0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    nu0: [2.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    rate: 1000.0
    substeps: 1
    mode: lockstep
    duration: 60.0
    current: [0.0, 0.0, 0.0]
    current_sigma: 0.0
    current_time_constant: 30.0
    current_seed: 0
    wait_for_subscribers: 1
    wait_for_clock_subscribers: 1
    wait_for_controller: true
    wait_for_trajectory: true
    wait_for_recorder: true
    start_delay: 1.0
controller:
  ros__parameters:
    controller: lpnn
    mass: 30.48
    inertia: [0.177, 3.45, 3.45]
    lam: [0.5, 0.5, 0.5, 1.0, 1.0, 1.0]
    k_pd: [200.0, 0.0, 0.0, 0.0, 300.0, 300.0]
    k_rb: [600.0, 0.0, 0.0, 0.0, 50.0, 50.0]
    boundary: [0.01, 0.0, 0.0, 0.0, 0.005, 0.005]
    actuation_mask: [1.0, 0.0, 0.0, 0.0, 1.0, 1.0]
    tau_max: [1000.0, 0.0, 0.0, 0.0, 500.0, 500.0]
    dt_max: 0.5
    adaptation.law: sigma
    adaptation.alpha: 0.01
    adaptation.gamma: 100.0
    adaptation.w_max: 0.0
    adaptation.dead_zone: 0.0
    adaptation.freeze_on_saturation: false
    adaptation.method: exact
    adaptation.mask_unactuated: true
    depth.kp: 0.0
    depth.kd: 0.0
    depth.pitch_max: 0.35
    mode: lockstep
    vehicle_name: remus100_prestero_neutral
    wait_for_subscribers: 2
    wait_for_telemetry_subscribers: 1
trajectory:
  ros__parameters: {scenario: paper_tuned, mode: lockstep, wait_for_subscribers: 2}
recorder:
  ros__parameters: {bag_path: bags/paper_tuned, stamp_source: header}
