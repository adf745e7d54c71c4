# ROS 2 params file for scenario 'bluerov2_waypoints'.
# Written by: auv-nn params --scenario bluerov2_waypoints
# Use: ros2 run auv_nn_control <node> --ros-args --params-file <this file>
plant:
  ros__parameters:
    vehicle: bluerov2_heavy
    eta0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    nu0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    rate: 100.0
    substeps: 1
    mode: lockstep
    duration: 40.0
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
    mass: 13.5
    inertia: [0.26, 0.23, 0.37]
    lam: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    k_pd: [100.0, 100.0, 160.0, 2.0, 2.0, 3.0]
    k_rb: [20.0, 20.0, 20.0, 2.0, 2.0, 2.0]
    boundary: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    actuation_mask: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    tau_max: [100.0, 100.0, 100.0, 30.0, 30.0, 30.0]
    dt_max: 0.5
    adaptation.law: sigma
    adaptation.alpha: 0.05
    adaptation.gamma: 1.0
    adaptation.w_max: 0.0
    adaptation.dead_zone: 0.0
    adaptation.freeze_on_saturation: false
    adaptation.method: exact
    adaptation.mask_unactuated: false
    depth.kp: 0.0
    depth.kd: 0.0
    depth.pitch_max: 0.35
    mode: lockstep
    vehicle_name: bluerov2_heavy
    wait_for_subscribers: 2
    wait_for_telemetry_subscribers: 1
trajectory:
  ros__parameters: {scenario: bluerov2_waypoints, mode: lockstep, wait_for_subscribers: 2}
recorder:
  ros__parameters: {bag_path: bags/bluerov2_waypoints, stamp_source: header}
