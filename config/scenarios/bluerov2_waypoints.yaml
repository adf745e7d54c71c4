# The fully actuated BlueROV2 Heavy through a box of waypoints, all six DOFs controlled.
name: bluerov2_waypoints
description: >-
  Rest-to-rest minimum-jerk segments through four waypoints with a yaw turn; every DOF is
  actuated, so K_PD and Lambda act on all six.  Gains are this package's tuning, not published.
vehicle: bluerov2_heavy
duration: 40.0
dt: 0.01
plant:
  substeps: 1
  eta0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  nu0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  current: {v_c: [0.0, 0.0, 0.0], sigma: 0.0, time_constant: 30.0, seed: 0}
trajectory:
  type: waypoints
  waypoints:
    - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    - [2.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    - [2.0, 2.0, 1.0, 0.0, 0.0, 1.5708]
    - [0.0, 2.0, 0.5, 0.0, 0.0, 3.1416]
    - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  times: [0.0, 10.0, 20.0, 30.0, 40.0]
controller:
  kind: lpnn
  mass: 13.5
  inertia: [0.26, 0.23, 0.37]
  lam: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  k_pd: [100.0, 100.0, 160.0, 2.0, 2.0, 3.0]
  k_rb: [20.0, 20.0, 20.0, 2.0, 2.0, 2.0]
  boundary: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
  actuation_mask: [1, 1, 1, 1, 1, 1]
  tau_max: [100.0, 100.0, 100.0, 30.0, 30.0, 30.0]
  dt_max: 0.5
  adaptation:
    law: sigma
    alpha: 0.05
    gamma: 1.0
    w_max: .inf
    dead_zone: 0.0
    freeze_on_saturation: false
    method: exact
