# Copyright 2026 The auv_nn_control Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Unit tests of the plant model: mass matrices, Coriolis terms, energy, drag, restoring, loading.

Expected values are physics worked out here: Fossen's M_RB (Handbook 2021, eq. 3.44) built from
the raw YAML numbers, Euler's rigid-body equations, the Munk moment of Prestero's tables,
kinetic-energy conservation of the undamped model, the axial-drag terminal speed
sqrt(X / 1.62) of data/vehicles.md and the righting moment -z_G W sin(theta).
"""

import glob
import math
import os

from auv_sim.integrators import rk4_step
from auv_sim.kinematics import skew
from auv_sim.simulator import Plant
from auv_sim.vehicle import (
    ConfigError, coriolis_times_nu, dynamics, load_vehicle, mass_matrix_rb, restoring, Vehicle,
    vehicle_dir)
import numpy as np
import pytest
import yaml

VEHICLE_FILES = sorted(glob.glob(os.path.join(vehicle_dir(), '*.yaml')))
VEHICLE_IDS = [os.path.basename(p)[:-5] for p in VEHICLE_FILES]
# SNAME added-mass derivative -> (row, column) of M_A = -[derivative] (Fossen 2021, ch. 6).
ADDED_MASS_INDEX = {
    'X_udot': (0, 0), 'Y_vdot': (1, 1), 'Z_wdot': (2, 2), 'K_pdot': (3, 3), 'M_qdot': (4, 4),
    'N_rdot': (5, 5), 'Y_rdot': (1, 5), 'N_vdot': (5, 1), 'Z_qdot': (2, 4), 'M_wdot': (4, 2),
}
# Relative drift of 0.5 nu^T M nu allowed over 20 s of RK4 at dt = 0.01 s (measured: < 1e-8).
ENERGY_RTOL = 1e-6


@pytest.fixture
def rng() -> np.random.Generator:
    """Return a seeded generator."""
    return np.random.default_rng(7)


def raw(path: str) -> dict:
    """Return the YAML mapping of a vehicle file."""
    with open(path, 'r', encoding='utf-8') as f:
        return yaml.safe_load(f)


def conservative(v: Vehicle) -> Vehicle:
    """
    Return the vehicle without damping, lift and restoring forces.

    W = B with r_G = r_B = 0 removes g(eta); M_RB is rebuilt for r_G = 0 explicitly (see
    test_replace_recomputes_rigid_body_mass_matrix: replace() keeps the old M_RB).
    """
    return v.replace(D_L=np.zeros(6), Q=np.zeros((6, 6)), L=np.zeros((6, 6)), B=v.W,
                     r_G=np.zeros(3), r_B=np.zeros(3),
                     M_RB=mass_matrix_rb(v.mass, v.inertia, np.zeros(3)))


def kinetic_energy(v: Vehicle, nu: np.ndarray) -> float:
    """Return 0.5 nu^T (M_RB + M_A) nu, J."""
    return 0.5 * float(nu @ (v.M_RB + v.M_A) @ nu)


# ------------------------------------------------------------------------------------------
# Mass matrices and Coriolis terms
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_mass_matrices_match_the_file(path):
    """Check M_RB (Fossen eq. 3.44) and M_A against matrices built here from the raw YAML."""
    d = raw(path)
    v = load_vehicle(path)
    m = float(d['mass'])
    inertia = np.array(d['inertia'], dtype=float)
    inertia = np.diag(inertia) if inertia.shape == (3,) else inertia
    r_G = np.array(d['r_G'], dtype=float)
    S = np.array([[0.0, -r_G[2], r_G[1]], [r_G[2], 0.0, -r_G[0]], [-r_G[1], r_G[0], 0.0]])
    M_RB = np.block([[m * np.eye(3), -m * S], [m * S, inertia]])
    M_A = np.zeros((6, 6))
    for key, value in (d.get('added_mass') or {}).items():
        M_A[ADDED_MASS_INDEX[key]] = -float(value)
    assert np.allclose(v.M_RB, M_RB, atol=1e-12)
    assert np.allclose(v.M_A, M_A, atol=1e-12)
    assert np.allclose(v.M, M_RB + M_A, atol=1e-12)
    assert np.allclose(v.M_inv @ v.M, np.eye(6), atol=1e-10)
    assert np.allclose(v.rigid_body_diag, [m, m, m] + list(np.diag(inertia)))


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_total_mass_matrix_is_symmetric_positive_definite(path):
    """Check M = M_RB + M_A is symmetric positive definite for every shipped vehicle."""
    v = load_vehicle(path)
    M = v.M_RB + v.M_A
    assert np.allclose(M, M.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0.0)
    assert np.all(np.linalg.eigvalsh(v.M_RB) > 0.0)


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_coriolis_does_no_work(path, rng):
    """Check nu^T C(nu) nu = 0 for C_RB and C_A on random nu (skew-symmetric C)."""
    v = load_vehicle(path)
    for _ in range(100):
        nu = rng.normal(size=6) * np.array([2.0, 1.0, 1.0, 1.0, 0.5, 0.5])
        for M in (v.M_RB, v.M_A):
            c = coriolis_times_nu(M, nu)
            assert abs(nu @ c) <= 1e-12 * max(1.0, np.linalg.norm(c) * np.linalg.norm(nu))
        # Not trivially zero: the rigid-body term of a rotating, moving body is not.
        assert np.linalg.norm(coriolis_times_nu(v.M_RB, nu)) > 1e-3


def test_rigid_body_coriolis_is_newton_euler(rng):
    """Check C_RB(nu) nu = [m w x v, w x I w] for a body with r_G = 0 (Euler's equations)."""
    m = 13.5
    inertia = np.diag([0.26, 0.23, 0.37])
    M_RB = mass_matrix_rb(m, inertia, np.zeros(3))
    for _ in range(20):
        nu = rng.normal(size=6)
        v_lin, omega = nu[:3], nu[3:]
        expected = np.concatenate((m * np.cross(omega, v_lin),
                                   np.cross(omega, inertia @ omega)))
        assert np.allclose(coriolis_times_nu(M_RB, nu), expected, atol=1e-12)


def test_rigid_body_coriolis_with_offset_centre_of_gravity(rng):
    """Check C_RB nu for r_G != 0 against the explicit matrix of Fossen eq. 3.57 (CO form)."""
    m, r_G = 30.48, np.array([0.01, -0.02, 0.0196])
    inertia = np.array([[0.177, 0.01, 0.0], [0.01, 3.45, 0.02], [0.0, 0.02, 3.45]])
    M_RB = mass_matrix_rb(m, inertia, r_G)
    for _ in range(20):
        nu = rng.normal(size=6)
        v_lin, w = nu[:3], nu[3:]
        # Fossen (3.57): C_RB = [[m S(w), -m S(w) S(r_g)], [m S(r_g) S(w), -S(I_o w)]].
        C = np.block([[m * skew(w), -m * skew(w) @ skew(r_G)],
                      [m * skew(r_G) @ skew(w), -skew(inertia @ w)]])
        assert np.allclose(coriolis_times_nu(M_RB, nu), C @ nu, atol=1e-12)
        assert abs(nu @ C @ nu) < 1e-12 * max(1.0, np.linalg.norm(v_lin) ** 2)


def test_added_mass_coriolis_gives_prestero_munk_moments():
    """Check -C_A(nu) nu has the Munk moments of Prestero's tables: M_uwa = -N_uva = 34.57."""
    v = load_vehicle('remus100_prestero')
    munk = 35.5 - 0.93  # -(Z_wdot - X_udot) = 34.57 kg (the thesis prints 34.6)
    u, w, vv = 1.7, 0.3, -0.2
    force = -coriolis_times_nu(v.M_A, np.array([u, 0.0, w, 0.0, 0.0, 0.0]))
    assert force[4] == pytest.approx(munk * u * w, rel=1e-12)
    force = -coriolis_times_nu(v.M_A, np.array([u, vv, 0.0, 0.0, 0.0, 0.0]))
    assert force[5] == pytest.approx(-munk * u * vv, rel=1e-12)


# ------------------------------------------------------------------------------------------
# Energy, drag, restoring
# ------------------------------------------------------------------------------------------

def _energy_drift(v: Vehicle, nu0: np.ndarray, duration: float = 20.0, dt: float = 0.01):
    plant = Plant(v, nu0=nu0)
    E0 = kinetic_energy(v, nu0)
    drift, moved, theta_max = 0.0, 0.0, 0.0
    for _ in range(int(round(duration / dt))):
        x, _ = plant.step(np.zeros(6), dt)
        drift = max(drift, abs(kinetic_energy(v, x[6:]) - E0) / E0)
        moved = max(moved, float(np.max(np.abs(x[6:] - nu0))))
        theta_max = max(theta_max, abs(x[4]))
    return drift, moved, theta_max


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_kinetic_energy_conserved_in_the_horizontal_plane(path):
    """
    Check 0.5 nu^T M nu is conserved within ENERGY_RTOL over 20 s without dissipation.

    Motion in u, v, r stays in the plane (theta = 0 exactly, far from the Euler singularity)
    while the Munk moment exchanges energy between surge, sway and yaw.
    """
    v = conservative(load_vehicle(path))
    drift, moved, theta_max = _energy_drift(v, np.array([1.0, 0.3, 0.0, 0.0, 0.0, 0.2]))
    assert drift < ENERGY_RTOL
    assert moved > 0.1  # nu really evolved: the test is not of a trivial equilibrium
    assert theta_max == 0.0


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_kinetic_energy_conserved_in_six_dof(path):
    """Check 0.5 nu^T M nu is conserved within ENERGY_RTOL over 20 s of tumbling in 6 DOF."""
    v = conservative(load_vehicle(path))
    drift, moved, _ = _energy_drift(v, np.array([0.5, 0.1, 0.1, 0.3, 0.1, 0.1]))
    assert drift < ENERGY_RTOL
    assert moved > 0.1


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
def test_plant_step_is_rk4_of_the_dynamics(path, rng):
    """Check Plant.step equals rk4_step(dynamics) on the masked, clipped wrench (to 1e-12)."""
    v = load_vehicle(path)
    for _ in range(5):
        eta0 = np.concatenate((rng.normal(size=3), rng.uniform(-0.5, 0.5, 3)))
        nu0 = rng.normal(size=6) * 0.5
        tau = rng.normal(size=6) * 2.0 * v.tau_max
        plant = Plant(v, eta0=eta0, nu0=nu0)
        x, nu_dot = plant.step(tau, 0.02)
        applied = np.clip(tau, -v.tau_max, v.tau_max) * v.actuation_mask
        assert np.allclose(plant.tau_applied, applied, rtol=1e-15, atol=0.0)
        ref = rk4_step(dynamics, 0.0, np.concatenate((eta0, nu0)), applied, {'vehicle': v}, 0.02)
        assert np.allclose(x, ref, rtol=1e-12, atol=1e-12)
        ref_acc = dynamics(0.02, ref, applied, {'vehicle': v})[6:]
        assert np.allclose(nu_dot, ref_acc, rtol=1e-10, atol=1e-10)
        assert plant.t == pytest.approx(0.02)


def test_surge_equilibrium_under_constant_thrust():
    """Check nu_dot = 0 at u* = sqrt(X / 1.62), level, for remus100_prestero_neutral."""
    v = load_vehicle('remus100_prestero_neutral')
    for X in (1.0, 10.0, 50.0):
        u_star = math.sqrt(X / 1.62)
        x = np.zeros(12)
        x[6] = u_star
        x_dot = dynamics(0.0, x, np.array([X, 0.0, 0.0, 0.0, 0.0, 0.0]), {'vehicle': v})
        assert x_dot[0] == pytest.approx(u_star, rel=1e-15)
        assert np.allclose(x_dot[6:], 0.0, atol=1e-12)
        # Slower accelerates, faster decelerates: the equilibrium is stable in surge.
        x[6] = 0.9 * u_star
        assert dynamics(0.0, x, np.array([X, 0, 0, 0, 0, 0.0]), {'vehicle': v})[6] > 0.0
        x[6] = 1.1 * u_star
        assert dynamics(0.0, x, np.array([X, 0, 0, 0, 0, 0.0]), {'vehicle': v})[6] < 0.0


def test_terminal_surge_speed_with_pitch_and_yaw_held():
    """
    Check the plant settles at u = sqrt(X / 1.62) under constant X = 10 N.

    The vehicle is open-loop unstable in pitch (Munk moment): left alone from a small pitch
    and heave offset it tumbles.  A PD on tau_theta and tau_psi holds the attitude; at the
    equilibrium (theta = psi = 0, q = r = 0) it applies no moment and so leaves the surge
    balance X = 1.62 u^2 unchanged.
    """
    v = load_vehicle('remus100_prestero_neutral')
    X, dt = 10.0, 0.01
    u_star = math.sqrt(X / 1.62)
    plant = Plant(v, eta0=[0.0, 0.0, 0.0, 0.0, 0.05, 0.0], nu0=[0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    for _ in range(6000):  # 60 s: about 15 surge time constants
        eta, nu = plant.x[:6], plant.x[6:]
        plant.step(np.array([X, 0.0, 0.0, 0.0, -40.0 * eta[4] - 20.0 * nu[4],
                             -40.0 * eta[5] - 20.0 * nu[5]]), dt)
    assert plant.nu[0] == pytest.approx(u_star, rel=1e-5)
    assert np.allclose(plant.nu[1:], 0.0, atol=1e-5)
    assert abs(plant.eta[4]) < 1e-5
    assert np.allclose(plant.nu_dot, 0.0, atol=1e-5)


def test_open_loop_pitch_is_unstable():
    """Check the premise of the test above: without the pitch PD the attitude diverges."""
    v = load_vehicle('remus100_prestero_neutral')
    plant = Plant(v, eta0=[0.0, 0.0, 0.0, 0.0, 0.05, 0.0], nu0=[0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    for _ in range(2000):
        plant.step(np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 0.01)
    assert abs(plant.eta[4]) > 0.2


@pytest.mark.parametrize('theta', [0.1, -0.3, 0.7])
def test_righting_moment_of_a_pitched_neutral_vehicle(theta):
    """Check a neutral vehicle at rest, pitched, feels the pitch moment -z_G W sin(theta)."""
    v = load_vehicle('remus100_prestero_neutral')
    z_G, W = 0.0196, 299.0
    x = np.zeros(12)
    x[4] = theta
    nu_dot = dynamics(0.0, x, np.zeros(6), {'vehicle': v})[6:]
    wrench = v.M @ nu_dot  # at rest the only force is -g(eta)
    expected = np.array([0.0, 0.0, 0.0, 0.0, -z_G * W * math.sin(theta), 0.0])
    assert np.allclose(wrench, expected, atol=1e-12)
    assert np.allclose(-restoring(v, x[:6]), expected, atol=1e-12)
    assert nu_dot[4] * theta < 0.0  # restores towards level


def test_righting_moment_in_roll_and_net_buoyancy():
    """Check roll moment -z_G W cos(theta) sin(phi), and a buoyant vehicle rising (B > W)."""
    v = load_vehicle('remus100_prestero_neutral')
    phi, theta = 0.4, 0.2
    eta = np.array([0.0, 0.0, 0.0, phi, theta, 0.0])
    g = restoring(v, eta)
    assert -g[3] == pytest.approx(-0.0196 * 299.0 * math.cos(theta) * math.sin(phi), rel=1e-12)
    buoyant = load_vehicle('remus100_prestero')  # W = 299 N, B = 308 N
    x = np.zeros(12)
    wrench = buoyant.M @ dynamics(0.0, x, np.zeros(6), {'vehicle': buoyant})[6:]
    assert wrench[2] == pytest.approx(299.0 - 308.0, rel=1e-12)  # NED: negative Z is up
    # The payload-drop override: W and B passed at run time win over the file.
    assert np.allclose(restoring(buoyant, np.zeros(6), W=100.0, B=100.0), 0.0, atol=1e-15)


def test_axial_drag_is_quadratic():
    """Check the surge drag force is X_u|u| u |u| = -1.62 u |u| for the Prestero set."""
    v = load_vehicle('remus100_prestero_neutral')
    for u in (2.0, -1.5):
        x = np.zeros(12)
        x[6] = u
        wrench = v.M @ dynamics(0.0, x, np.zeros(6), {'vehicle': v})[6:]
        assert wrench[0] == pytest.approx(-1.62 * u * abs(u), rel=1e-12)


def test_replace_recomputes_rigid_body_mass_matrix():
    """Check replace(mass=..., r_G=...) gives the M_RB of Fossen eq. 3.44 for the new values."""
    v = load_vehicle('remus100_prestero')
    w = v.replace(mass=40.0, r_G=np.array([0.0, 0.0, 0.05]))
    assert np.allclose(w.M_RB, mass_matrix_rb(40.0, v.inertia, np.array([0.0, 0.0, 0.05])))
    assert np.allclose(w.M, w.M_RB + w.M_A)


# ------------------------------------------------------------------------------------------
# Loading and validation
# ------------------------------------------------------------------------------------------

def _set(d: dict, dotted: str, value) -> None:
    parts = dotted.split('.')
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value


def _delete(d: dict, key: str) -> None:
    del d[key]


# (case id, mutation of the raw mapping, strings the error message must contain)
BAD_FIELDS = [
    ('missing mass', lambda d: _delete(d, 'mass'), ['mass', 'missing']),
    ('missing buoyancy', lambda d: _delete(d, 'buoyancy'), ['buoyancy']),
    ('missing source', lambda d: _delete(d, 'source'), ['source']),
    ('negative mass', lambda d: _set(d, 'mass', -1.0), ['mass']),
    ('weight not a number', lambda d: _set(d, 'weight', 'heavy'), ['weight']),
    ('r_G wrong length', lambda d: _set(d, 'r_G', [0.0, 0.0]), ['r_G']),
    ('damping_linear wrong length', lambda d: _set(d, 'damping_linear', [1.0] * 5),
     ['damping_linear']),
    ('mask wrong length', lambda d: _set(d, 'actuation.mask', [1, 1, 1]), ['actuation.mask']),
    ('mask not 0/1', lambda d: _set(d, 'actuation.mask', [1, 2, 0, 0, 1, 1]),
     ['actuation.mask']),
    ('inertia not PD', lambda d: _set(d, 'inertia', [0.1, -1.0, 1.0]), ['inertia']),
    ('positive X_u|u|', lambda d: _set(d, 'damping_quadratic.X_uu', 1.62), ['X_uu']),
    ('positive X_udot', lambda d: _set(d, 'added_mass.X_udot', 5.0), ['X_udot']),
    ('non-symmetric added mass',
     lambda d: (_set(d, 'added_mass.Y_rdot', 1.93), _set(d, 'added_mass.N_vdot', 3.0)),
     ['added_mass', 'Y_rdot']),
    ('non-PD M',
     lambda d: (_set(d, 'added_mass.Y_rdot', 100.0), _set(d, 'added_mass.N_vdot', 100.0)),
     ['added_mass', 'positive definite']),
    ('unknown derivative', lambda d: _set(d, 'damping_quadratic.X_uuu', -1.0), ['X_uuu']),
    ('unknown lift derivative', lambda d: _set(d, 'lift_fin.K_up', 1.0), ['K_up']),
]


@pytest.mark.parametrize('path', VEHICLE_FILES, ids=VEHICLE_IDS)
@pytest.mark.parametrize('case, mutate, needles', BAD_FIELDS, ids=[b[0] for b in BAD_FIELDS])
def test_bad_field_raises_config_error_naming_file_and_key(path, case, mutate, needles,
                                                           tmp_path):
    """Check a vehicle file with one bad field raises ConfigError naming the file and key."""
    d = raw(path)
    mutate(d)
    bad = tmp_path / f'bad_{os.path.basename(path)}'
    bad.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError) as info:
        load_vehicle(str(bad))
    msg = str(info.value)
    assert str(bad) in msg
    for needle in needles:
        assert needle in msg, f'{case}: {needle!r} not in {msg!r}'


def test_unknown_top_level_key_raises(tmp_path):
    """Check a misspelt top-level key is refused with the file and key in the message."""
    d = raw(os.path.join(vehicle_dir(), 'bluerov2_heavy.yaml'))
    d['damping_lineer'] = d.pop('damping_linear')
    bad = tmp_path / 'typo.yaml'
    bad.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match='damping_lineer') as info:
        load_vehicle(str(bad))
    assert str(bad) in str(info.value)


def test_unloadable_files_raise_config_error(tmp_path):
    """Check a missing file, invalid YAML and a non-mapping raise ConfigError naming the file."""
    with pytest.raises(ConfigError, match='no_such_vehicle'):
        load_vehicle('no_such_vehicle')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('mass: [1, 2\n')
    with pytest.raises(ConfigError, match='broken.yaml'):
        load_vehicle(str(broken))
    listy = tmp_path / 'list.yaml'
    listy.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='list.yaml'):
        load_vehicle(str(listy))
    assert issubclass(ConfigError, ValueError)
