# BlueROV2 Heavy: fully actuated by eight thrusters.
name: bluerov2_heavy
source: >-
  M. von Benzon et al., "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater
  Robot", J. Mar. Sci. Eng. 10(12):1898, 2022 (parameters from C.-J. Wu, Flinders Univ., 2018).
notes: >-
  Displaced volume 0.0134 m^3 in fresh water (rho = 1000 kg/m^3): B = rho g V.
  Origin at the centre of gravity; CB 1 cm above it.
mass: 13.5                          # kg
weight: 132.435                     # N, m g with g = 9.81
buoyancy: 131.454                   # N, rho g V
r_G: [0.0, 0.0, 0.0]
r_B: [0.0, 0.0, -0.01]
inertia: [0.26, 0.23, 0.37]         # kg m^2
added_mass:
  X_udot: -6.36
  Y_vdot: -7.12
  Z_wdot: -18.69
  K_pdot: -0.186
  M_qdot: -0.135
  N_rdot: -0.222
damping_linear: [13.7, 0.0, 33.0, 0.0, 0.8, 0.0]
damping_quadratic:
  X_uu: -141.0
  Y_vv: -217.0
  Z_ww: -190.0
  K_pp: -1.19
  M_qq: -0.47
  N_rr: -1.50
actuation:
  mask: [1, 1, 1, 1, 1, 1]
  # Simulation envelope of this package (not a published figure).
  tau_max: [100.0, 100.0, 100.0, 30.0, 30.0, 30.0]
