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
Check the batched core against the single-vehicle code, vehicle by vehicle, to 1e-12.

N = 5 different vehicles (the shipped sets, one with dense matrices, masses and weights
spread) and N = 5 different gain sets (pd, smc, lpnn with each adaptation option), over 200
steps.  "Relative" is norm-wise: ``max |a - b| <= rtol * max |b|``.
"""

from auv_nn_control.core.adaptation import AdaptationConfig
from auv_nn_control.core.basis import basis
from auv_nn_control.core.batch import (
    basis_rows, BatchController, BatchGains, desired_to_body_rows, earth_rates_rows)
from auv_nn_control.core.controllers import (
    ControllerError, desired_to_body, desired_to_earth, make_controller)
from auv_nn_control.sim.scenario import load_scenario
from auv_nn_control.sim.simulation import build_plant, metrics, run, run_batch
from auv_sim.batch import BatchError, BatchPlant, VehicleBatch
from auv_sim.disturbances import OceanCurrent, parse_events, WrenchPulse
from auv_sim.fast import derivative_rows, rk4_rows
from auv_sim.integrators import rk4, rk4_step
from auv_sim.kinematics import KinematicsError
from auv_sim.model import Coefficients, derivative, packed, restoring_coefficients
from auv_sim.simulator import Plant
from auv_sim.vehicle import dynamics, load_vehicle
import numpy as np
import pytest

RTOL = 1e-12
N = 5


def assert_close(a, b, rtol: float = RTOL) -> None:
    """
    Assert norm-wise relative agreement.

    Parameters
    ----------
    a, b : array_like
        Result and reference.
    rtol : float
        Tolerance relative to ``max |b|``.

    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    err = float(np.max(np.abs(a - b)))
    assert err <= rtol * scale, f'relative error {err / scale:.3e} > {rtol:g}'


@pytest.fixture(scope='module')
def vehicles():
    """Return five different vehicles, one with dense matrices."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    base = load_vehicle('remus100_prestero')
    dense = base.replace(r_G=np.array([0.01, -0.02, 0.03]), r_B=np.array([0.0, 0.01, -0.01]),
                         M_A=A @ A.T + 5.0 * np.eye(6), D_L=np.abs(rng.normal(size=6)),
                         Q=-np.abs(rng.normal(size=(6, 6))), L=rng.normal(size=(6, 6)))
    neutral = load_vehicle('remus100_prestero_neutral')
    return [base, neutral.replace(mass=33.0, W=310.0), load_vehicle('remus100_fossen'),
            load_vehicle('bluerov2_heavy'), dense]


def test_vehicle_batch_stacks_and_validates(vehicles):
    """Check the stacked shapes and that a wrong shape is refused with its name."""
    b = VehicleBatch.from_vehicles(vehicles)
    assert len(b) == N and b.M_inv.shape == (N, 6, 6) and b.W.shape == (N,)
    assert np.array_equal(b.M_inv[3], vehicles[3].M_inv)
    with pytest.raises(BatchError, match='D_L'):
        VehicleBatch(**{**{f: getattr(b, f) for f in b.__dataclass_fields__},
                        'D_L': np.zeros((N, 5))})


def rows_model(batch, x, tau, v_c, td, W, B):
    """
    Return the compiled model's arguments on rows for batch-first inputs.

    Returns
    -------
    tuple
        ``(K, x, tau, g, v_c)``, component-major.

    """
    tau = tau if td is None else tau + td
    W = batch.W if W is None else W
    B = batch.B if B is None else B
    g = np.array([np.broadcast_to(gi, (len(batch),))
                  for gi in restoring_coefficients(W, B, batch.r_G, batch.r_B)])
    return packed(batch), x.T, tau.T, g, None if v_c is None else v_c.T


def test_derivative_and_step_match_single(vehicles):
    """Check the compiled model per vehicle against the matrix form, with current, W/B."""
    batch = VehicleBatch.from_vehicles(vehicles)
    rng = np.random.default_rng(1)
    for trial in range(8):
        x = rng.normal(size=(N, 12)) * np.array([5, 5, 5, 0.5, 0.5, 3, 2, .5, .5, .3, .3, .3])
        tau = rng.normal(size=(N, 6)) * 30.0
        v_c = rng.normal(size=(N, 3)) * 0.5 if trial % 2 else None
        td = rng.normal(size=(N, 6)) * 5.0 if trial % 3 == 0 else None
        W = rng.uniform(250.0, 350.0, size=N) if trial >= 6 else None
        B = 300.0 if trial >= 6 else None
        K, xr, tr, g, vr = rows_model(batch, x, tau, v_c, td, W, B)
        d = derivative_rows(0.0, K, xr, tr, g, vr).T
        x1 = rk4_rows(0.0, K, xr, tr, g, vr, 0.01, 2).T
        for i, v in enumerate(vehicles):
            p = {'vehicle': v}
            if v_c is not None:
                p['v_c'] = v_c[i]
            if td is not None:
                p['tau_dist'] = td[i]
            if W is not None:
                p['W'], p['B'] = W[i], B
            assert_close(d[i], dynamics(0.0, x[i], tau[i], p))
            assert_close(x1[i], rk4_step(dynamics, 0.0, x[i], tau[i], p, 0.02, 2))
            c = Coefficients(v)
            g_i = (c.g_nominal if W is None else c.restoring_coefficients(W[i], B))
            one = rk4(derivative, 0.0, x[i].tolist(), 0.01, 2, c, tr[:, i].tolist(), g_i,
                      None if v_c is None else v_c[i].tolist())
            assert np.array_equal(x1[i], one), 'compiled = plain Python, to the bit'


def test_plant_matches_single_over_200_steps(vehicles):
    """Check BatchPlant against five Plants (limits, masks, constant currents) for 200 steps."""
    rng = np.random.default_rng(2)
    eta0 = rng.normal(size=(N, 6)) * 0.2
    nu0 = rng.normal(size=(N, 6)) * 0.3
    v_c = rng.normal(size=(N, 3)) * 0.3
    v_c[0] = 0.0
    batch = BatchPlant(vehicles, eta0, nu0, v_c=v_c, substeps=2)
    singles = [Plant(v, eta0[i], nu0[i], current=OceanCurrent(v_c[i]), substeps=2)
               for i, v in enumerate(vehicles)]
    assert_close(batch.nu_dot, np.array([p.nu_dot for p in singles]))
    for _ in range(200):
        tau = rng.normal(size=(N, 6)) * 400.0
        x, nu_dot = batch.step(tau, 0.002)
        for i, p in enumerate(singles):
            xi, ndi = p.step(tau[i], 0.002)
            assert_close(x[i], xi)
            assert_close(nu_dot[i], ndi, 1e-10)
            assert_close(batch.tau_applied[i], p.tau_applied)


def test_singular_attitude_raises_or_marks_nan(vehicles):
    """Check 'raise' names the vehicle and 'nan' poisons only that vehicle."""
    eta0 = np.zeros((N, 6))
    eta0[2, 4] = np.pi / 2
    with pytest.raises(KinematicsError, match=r'theta = 1\.570796 .*vehicle 2 \(remus100_f'):
        BatchPlant(vehicles, eta0)
    for singular in ('raise', 'nan'):
        batch = BatchPlant(vehicles, np.zeros(6), np.array([1.0, 0, 0, 0, 0.1, 0]), substeps=2,
                           singular=singular)
        batch.rows()[0][4, 2] = np.pi / 2  # the views of the state: vehicle 2 at 90 deg
        before = batch.x
        if singular == 'raise':
            with pytest.raises(KinematicsError, match=r'1\.570796 .*vehicle 2 \(remus100_f'):
                batch.step(np.zeros((N, 6)), 0.01)
            assert np.array_equal(batch.x, before), 'a raising step changes no state'
            continue
        x, nu_dot = batch.step(np.zeros((N, 6)), 0.01)
        assert np.all(np.isnan(x[2])) and np.all(np.isnan(nu_dot[2]))
        assert np.all(np.isfinite(np.delete(x, 2, axis=0)))
        assert np.all(np.isfinite(np.delete(nu_dot, 2, axis=0)))
    with pytest.raises(ValueError, match='singular'):
        BatchPlant(vehicles, singular='warn')


def test_plant_runs_every_disturbance_like_single(vehicles):
    """Check BatchPlant under events, pulses and a Gauss-Markov current against Plants."""
    rng = np.random.default_rng(7)
    eta0, nu0 = rng.normal(size=(N, 6)) * 0.2, rng.normal(size=(N, 6)) * 0.3
    events = parse_events([
        {'type': 'current_step', 't': 0.05, 'v_c': [0.2, 0.1, 0.0]},
        {'type': 'wrench_pulse', 't': 0.02, 'duration': 0.05, 'wrench': [5, 1, 1, .1, .2, .3]},
        {'type': 'actuator_loss', 't': 0.08, 'effectiveness': [0.5, 1, 1, 1, 0.7, 1]},
        {'type': 'buoyancy_change', 't': 0.1, 'delta_W': -5.0, 'delta_B': 1.0},
        {'type': 'sensor_dropout', 't': 0.12, 'duration': 0.02}])
    pulse = WrenchPulse(0.0, 0.03, (1.0, 0.0, 2.0, 0.0, 0.5, 0.0))
    v_c = rng.normal(size=(N, 3)) * 0.3
    seeds = [11, 12, 13, 14, 15]
    batch = BatchPlant(vehicles, eta0, nu0, substeps=2, events=events, pulses=[pulse],
                       current=OceanCurrent(v_c, 0.05, 5.0, seeds))
    singles = [Plant(v, eta0[i], nu0[i], current=OceanCurrent(v_c[i], 0.05, 5.0, seeds[i]),
                     substeps=2, events=events, pulses=[pulse]) for i, v in enumerate(vehicles)]
    dropped = []
    for _ in range(100):
        tau = rng.normal(size=(N, 6)) * 100.0
        x, nu_dot = batch.step(tau, 0.002)
        dropped.append(not batch.sensor_ok())
        for i, p in enumerate(singles):
            xi, ndi = p.step(tau[i], 0.002)
            assert_close(x[i], xi)
            assert_close(nu_dot[i], ndi, 1e-10)
            assert batch.sensor_ok() == p.sensor_ok()
    assert any(dropped) and not all(dropped)
    assert_close(batch.W, [v.W - 5.0 for v in vehicles])
    assert_close(batch.current.mean, np.broadcast_to([0.2, 0.1, 0.0], (N, 3)))
    batch.reset()
    assert batch.t == 0.0 and np.array_equal(batch.W, batch.batch.W)
    assert_close(batch.x, np.hstack((eta0, nu0)))


def configs():
    """
    Return five gain sets: pd, smc and three lpnn with different adaptation options.

    The lpnn batch mixes masked adaptation (runs 2 and 4) and adaptation on s (run 3).

    Returns
    -------
    list of ControllerConfig

    """
    base = load_scenario('paper').controller
    adapt = [
        AdaptationConfig(), AdaptationConfig(),
        AdaptationConfig(alpha=0.2, mask_unactuated=True),
        AdaptationConfig(law='e_mod', alpha=0.3, w_max=2.0, gamma=np.linspace(0.5, 2.0, 68)),
        AdaptationConfig(method='euler', alpha=0.1, dead_zone=0.2, freeze_on_saturation=True,
                         gamma=3.0, mask_unactuated=True),
    ]
    kinds = ['pd', 'smc', 'lpnn', 'lpnn', 'lpnn']
    return [base.with_changes(kind=kinds[i], k_pd=base.k_pd * (1.0 + 0.2 * i),
                              lam=base.lam * (1.0 + 0.1 * i), adaptation=adapt[i],
                              tau_max=np.array([1000.0, 0.0, 0.0, 0.0, 500.0, 500.0]) / (1 + i))
            for i in range(N)]


def test_gains_refuse_mixed_kinds():
    """Check that one batch runs one law."""
    with pytest.raises(ControllerError, match='one law'):
        BatchGains.from_configs(configs())


@pytest.mark.parametrize('group', [[0], [1], [2, 3, 4]])
def test_controllers_match_single_over_200_steps(group):
    """Check BatchController (incl. adaptation) against Controller.update for 200 steps."""
    cfgs = [configs()[i] for i in group]
    n = len(cfgs)
    batch = BatchController(BatchGains.from_configs(cfgs))
    singles = [make_controller(c) for c in cfgs]
    rng = np.random.default_rng(3)
    scale = np.array([3.0, 3.0, 3.0, 0.3, 0.3, 3.0])
    fields = ('tau', 'tau_cmd', 'u_ff', 'u_pd', 'u_nn', 'e', 's', 'q_dot', 'q_ddot',
              'weight_norms')
    adapted_any = np.zeros(n, dtype=bool)
    for k in range(200):
        eta = rng.normal(size=(n, 6)) * scale
        nu, nu_dot = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 0.3
        eta_d, nu_d, nu_dot_d = rng.normal(size=6) * scale, rng.normal(size=6), np.zeros(6)
        dt = None if k == 0 else (0.01 if k % 50 else 0.7)  # 0.7 > dt_max: no adaptation
        ob = batch.update(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d)
        adapted_any |= ob.adapted
        for i, c in enumerate(singles):
            o = c.update(dt, eta[i], nu[i], nu_dot[i], eta_d, nu_d, nu_dot_d)
            for f in fields:
                assert_close(getattr(ob, f)[i], getattr(o, f))
            assert ob.saturated[i] == o.saturated and ob.adapted[i] == o.adapted
            if cfgs[i].kind == 'lpnn':
                assert_close(batch.W[i], c.W)
    if cfgs[0].kind == 'lpnn':
        assert np.all(adapted_any)


def test_batched_kinematics_and_basis():
    """Check the row-wise frame math and basis against the single-vehicle functions."""
    rng = np.random.default_rng(4)
    eta = rng.normal(size=(6, N)) * 0.5
    a, b = rng.normal(size=(6, N)), rng.normal(size=(6, N))
    q_dot, q_ddot = earth_rates_rows(eta, a, b)
    nu_d, nu_dot_d = desired_to_body_rows(eta, a, b)
    phi = basis_rows(eta, a, b)
    for i in range(N):
        e1, e2 = desired_to_earth(eta[:, i], a[:, i], b[:, i])
        assert_close(q_dot[:, i], e1)
        assert_close(q_ddot[:, i], e2)
        d1, d2 = desired_to_body(eta[:, i], a[:, i], b[:, i])
        assert_close(nu_d[:, i], d1)
        assert_close(nu_dot_d[:, i], d2)
        assert_close(phi[i], basis(eta[:, i], a[:, i], b[:, i]))


def test_run_batch_matches_run(vehicles):
    """Check run_batch's RMS errors and weights against run(), each run on its own."""
    sc = load_scenario('paper').with_changes(duration=0.3, dt=0.001)
    vs = [vehicles[0], vehicles[1], vehicles[0], vehicles[1], vehicles[0]]
    cfgs = configs()
    currents = np.array([[0.0, 0.0, 0.0], [0.1, 0.05, 0.0], [0.0, 0.0, 0.0],
                         [-0.2, 0.1, 0.05], [0.05, 0.0, 0.02]])
    res = run_batch(sc, vs, cfgs, currents, settle=0.1)
    assert res.rms.shape == (N, 6) and res.kinds == tuple(c.kind for c in cfgs)
    assert np.all(res.bounded)
    for i in range(N):
        s = sc.with_changes(current={'v_c': currents[i].tolist(), 'sigma': 0.0,
                                     'time_constant': 30.0, 'seed': 0})
        r = run(s, controller=make_controller(cfgs[i]), plant=build_plant(s, vs[i]))
        assert_close(res.rms[i], metrics(r, settle=0.1)['rms'], 1e-10)
        assert_close(res.max_abs[i], np.max(np.abs(r.data['e']), axis=0), 1e-10)
        if r.W_final is not None:
            assert_close(res.W_final[i], r.W_final, 1e-10)


def test_run_batch_flags_unbounded_and_checks_inputs(vehicles):
    """Check the bounded flag and the input checks of run_batch."""
    sc = load_scenario('paper').with_changes(duration=0.05, dt=0.001)
    res = run_batch(sc, [vehicles[0]] * 2, None, e_max=1e-9)
    assert res.rms.shape == (2, 6) and not np.any(res.bounded)
    with pytest.raises(ValueError, match='same number of runs'):
        run_batch(sc, [vehicles[0]] * 2, configs()[:3])
    noisy = sc.with_changes(current={'v_c': [0.0, 0.0, 0.0], 'sigma': 0.1,
                                     'time_constant': 30.0, 'seed': 0})
    # a Gauss-Markov current (once refused): the scenario's, with its seed, in every run
    res = run_batch(noisy, [vehicles[0]] * 2)
    r = run(noisy, plant=build_plant(noisy, vehicles[0]))
    for i in range(2):
        assert_close(res.rms[i], metrics(r)['rms'], 1e-12)


def test_compiled_batch_of_perturbed_vehicles_matches_reference_on_any_thread_count():
    """
    Check BatchPlant on 1 and 2 threads against the matrix-form reference Plant per vehicle.

    Twelve perturbed vehicles (mass, damping, added mass spread), a Gauss-Markov current, a
    wrench pulse and a payload drop: the thread count changes no bit, and every vehicle
    follows ``Plant(reference=True)`` (`auv_sim.vehicle.dynamics`) to 1e-12.
    """
    rng = np.random.default_rng(11)
    base = load_vehicle('remus100_prestero')
    vs = [base.replace(mass=base.mass * (1 + 0.1 * rng.normal()),
                       D_L=base.D_L * rng.uniform(0.8, 1.2, 6),
                       Q=base.Q * rng.uniform(0.8, 1.2, (6, 6)))
          for _ in range(12)]
    eta0, nu0 = rng.normal(size=(12, 6)) * 0.2, rng.normal(size=(12, 6)) * 0.3
    v_c = rng.normal(size=(12, 3)) * 0.3
    pulse = WrenchPulse(0.01, 0.04, (5.0, 1.0, 2.0, 0.1, 0.5, 0.2))
    events = parse_events([{'type': 'buoyancy_change', 't': 0.05, 'delta_W': -4.0}])
    seeds = list(range(12))

    def batch(n_threads):
        return BatchPlant(vs, eta0, nu0, substeps=2, pulses=[pulse], events=events,
                          current=OceanCurrent(v_c, 0.05, 5.0, seeds), threads=n_threads)

    one, two = batch(1), batch(2)
    refs = [Plant(v, eta0[i], nu0[i], current=OceanCurrent(v_c[i], 0.05, 5.0, seeds[i]),
                  pulses=[pulse], events=events, substeps=2, reference=True)
            for i, v in enumerate(vs)]
    for _ in range(60):
        tau = rng.normal(size=(12, 6)) * 100.0
        x1, nd1 = one.step(tau, 0.002)
        x2, nd2 = two.step(tau, 0.002)
        assert np.array_equal(x1, x2) and np.array_equal(nd1, nd2)
        for i, p in enumerate(refs):
            xi, ndi = p.step(tau[i], 0.002)
            assert_close(x2[i], xi)
            assert_close(nd2[i], ndi, 1e-10)
    assert_close(two.W, [v.W - 4.0 for v in vs])


def test_kernels_are_keyed_on_the_model_sources():
    """Check the compiled kernels hold the hash of the model's sources (numba's cache key)."""
    from auv_sim import fast
    for kernels in fast._KERNELS.values():
        for kernel in kernels:
            cells = [c.cell_contents for c in kernel.py_func.__closure__]
            assert any(isinstance(c, str) and c.startswith(fast.SOURCES) for c in cells)
