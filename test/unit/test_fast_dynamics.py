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
Check the fast paths against the readable reference implementations they replace.

- `auv_sim.model.derivative` (the plant's one implementation, on floats) against the
  matrix-form oracle `auv_sim.vehicle.dynamics`, and its `auv_sim.integrators.rk4` step,
  with ocean current, disturbance wrench and W/B overrides; the same compiled
  (`auv_sim.fast`) against the plain Python, to the bit;
- `auv_sim.simulator.Plant` against ``Plant(reference=True)``;
- the float-level controllers against the matrix form of the law (the anchor of
  `auv_nn_control.bench.anchors`) and `desired_to_body` against ``np.linalg.solve``.

"Relative" is norm-wise: ``max |a - b| <= rtol * max |b|``.
"""

from auv_nn_control.bench.anchors import anchor_desired_to_body, AnchorController
from auv_nn_control.core.controllers import desired_to_body, make_controller
from auv_nn_control.sim.scenario import load_scenario
from auv_sim.disturbances import OceanCurrent, WrenchPulse
from auv_sim.fast import derivative_rows, rk4_rows
from auv_sim.integrators import rk4, rk4_step
from auv_sim.kinematics import KinematicsError
from auv_sim.model import Coefficients, derivative
from auv_sim.simulator import Plant
from auv_sim.vehicle import dynamics, list_vehicles, load_vehicle
import numpy as np
import pytest

RTOL = 1e-12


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
    scale = max(float(np.max(np.abs(b))), 1e-300)
    err = float(np.max(np.abs(a - b)))
    assert err <= rtol * scale, f'relative error {err / scale:.3e} > {rtol:g}'


def dense_vehicle(seed: int = 0):
    """
    Return a REMUS 100 variant whose every matrix is dense.

    Parameters
    ----------
    seed : int
        Seed of the random entries.

    Returns
    -------
    Vehicle

    """
    rng = np.random.default_rng(seed)
    v = load_vehicle('remus100_prestero')
    A = rng.normal(size=(6, 6))
    return v.replace(r_G=np.array([0.01, -0.02, 0.03]), r_B=np.array([0.005, 0.01, -0.01]),
                     M_A=A @ A.T + 5.0 * np.eye(6), D_L=np.abs(rng.normal(size=6)),
                     Q=-np.abs(rng.normal(size=(6, 6))), L=rng.normal(size=(6, 6)))


VEHICLES = list_vehicles() + ['dense']


def get_vehicle(name: str):
    """
    Return a shipped vehicle or the dense variant.

    Parameters
    ----------
    name : str
        A shipped name or ``'dense'``.

    Returns
    -------
    Vehicle

    """
    return dense_vehicle() if name == 'dense' else load_vehicle(name)


def cases(seed: int, n: int = 12):
    """
    Yield random states, wrenches and environment parameters.

    Parameters
    ----------
    seed : int
        Seed.
    n : int
        Number of cases.

    Yields
    ------
    tuple
        ``(x, tau, v_c, tau_dist, W, B)``, the last four possibly None.

    """
    rng = np.random.default_rng(seed)
    for k in range(n):
        x = rng.normal(size=12) * np.array([5, 5, 5, 0.5, 0.5, 3, 2, 0.5, 0.5, 0.3, 0.3, 0.3])
        tau = rng.normal(size=6) * 30.0
        v_c = rng.normal(size=3) * 0.5 if k % 2 else None
        tau_dist = rng.normal(size=6) * 5.0 if k % 3 == 0 else None
        W, B = (rng.uniform(250, 350), rng.uniform(250, 350)) if k % 4 == 1 else (None, None)
        yield x, tau, v_c, tau_dist, W, B


def params_of(v, v_c, tau_dist, W, B) -> dict:
    """
    Return the params mapping of `auv_sim.vehicle.dynamics`.

    Parameters
    ----------
    v : Vehicle
        The vehicle.
    v_c, tau_dist, W, B : optional
        Environment; None entries are left out.

    Returns
    -------
    dict

    """
    p = {'vehicle': v}
    for key, val in (('v_c', v_c), ('tau_dist', tau_dist), ('W', W), ('B', B)):
        if val is not None:
            p[key] = val
    return p


def model_inputs(c, tau, tau_dist, W, B) -> tuple:
    """
    Return the model's ``(tau, g)`` for a wrench, a disturbance and W/B overrides.

    Returns
    -------
    tuple

    """
    tau = tau if tau_dist is None else tau + tau_dist
    g = c.g_nominal if W is None and B is None else c.restoring_coefficients(W, B)
    return tau.tolist(), g


@pytest.mark.parametrize('name', VEHICLES)
def test_derivative_matches_reference(name):
    """Check the derivative against vehicle.dynamics for every shipped and a dense vehicle."""
    v = get_vehicle(name)
    c = Coefficients(v)
    for x, tau, v_c, tau_dist, W, B in cases(1):
        p = params_of(v, v_c, tau_dist, W, B)
        ref = dynamics(0.0, x, tau, p)
        vc = None if v_c is None else v_c.tolist()
        assert_close(derivative(0.0, x.tolist(), c, *model_inputs(c, tau, tau_dist, W, B), vc),
                     ref)


@pytest.mark.parametrize('name', VEHICLES)
@pytest.mark.parametrize('substeps', [1, 3])
def test_step_matches_rk4(name, substeps):
    """Check the RK4 step against rk4_step(vehicle.dynamics) with every environment input."""
    v = get_vehicle(name)
    c = Coefficients(v)
    for x, tau, v_c, tau_dist, W, B in cases(2):
        p = params_of(v, v_c, tau_dist, W, B)
        ref = rk4_step(dynamics, 0.0, x, tau, p, 0.02, substeps)
        vc = None if v_c is None else v_c.tolist()
        got = rk4(derivative, 0.0, x.tolist(), 0.02 / substeps, substeps, c,
                  *model_inputs(c, tau, tau_dist, W, B), vc)
        assert_close(got, ref)


@pytest.mark.parametrize('name', VEHICLES)
def test_compiled_model_is_the_python_model(name):
    """Check the compiled derivative and step equal the plain Python ones, to the bit."""
    v = get_vehicle(name)
    c = Coefficients(v)
    for x, tau, v_c, tau_dist, W, B in cases(3):
        tau_l, g = model_inputs(c, tau, tau_dist, W, B)
        vc = None if v_c is None else v_c.tolist()
        args = (c.packed[None], x[:, None], np.array(tau_l)[:, None], np.array(g)[:, None],
                None if v_c is None else v_c[:, None])
        assert np.array_equal(derivative_rows(0.0, *args, parallel=False)[:, 0],
                              derivative(0.0, x.tolist(), c, tau_l, g, vc))
        assert np.array_equal(rk4_rows(0.0, *args, 0.01, 2)[:, 0],
                              rk4(derivative, 0.0, x.tolist(), 0.01, 2, c, tau_l, g, vc))


def test_singular_attitude_raises():
    """Check the model is NaN at theta = pi/2 and the Plant raises the KinematicsError."""
    v = load_vehicle('remus100_prestero')
    c = Coefficients(v)
    x = [0.0] * 12
    x[4] = np.pi / 2
    assert all(np.isnan(derivative(0.0, x, c, [0.0] * 6, c.g_nominal)[6:]))
    with pytest.raises(KinematicsError, match=r'singular at theta = 1\.570796 rad'):
        Plant(v, eta0=x[:6])
    for compiled in (True, False):
        plant = Plant(v, nu0=[1.0, 0, 0, 0, 0.1, 0], compiled=compiled)
        plant.x[4] = np.pi / 2
        before = plant.x.copy()
        with pytest.raises(KinematicsError, match=r'singular at theta = 1\.570796 rad'):
            plant.step(np.zeros(6), 0.01)
        assert np.array_equal(plant.x, before)
    with pytest.raises(ValueError):
        rk4_step(dynamics, 0.0, np.zeros(12), np.zeros(6), {'vehicle': c}, 0.0)


def test_plant_matches_reference_plant():
    """Check Plant (compiled = plain Python) against Plant(reference=True) over 200 steps."""
    v = load_vehicle('remus100_prestero')
    rng = np.random.default_rng(3)

    def make(reference, compiled=True):
        return Plant(v, eta0=[1.0, -2.0, 3.0, 0.1, -0.05, 0.3],
                     nu0=[2.0, 0.1, -0.1, 0.05, 0.02, -0.03],
                     current=OceanCurrent([0.3, -0.2, 0.05], sigma=0.05, time_constant=5.0,
                                          seed=4),
                     pulses=[WrenchPulse(0.05, 0.1, (5.0, 2.0, 1.0, 0.5, 0.2, 0.1))],
                     substeps=2, effectiveness=[1.0, 1.0, 1.0, 1.0, 0.8, 1.0],
                     reference=reference, compiled=compiled)

    fast, ref, python = make(False), make(True), make(False, compiled=False)
    assert_close(fast.nu_dot, ref.nu_dot)
    for _ in range(200):
        tau = rng.normal(size=6) * 200.0
        x_f, nd_f = fast.step(tau, 0.001)
        x_r, nd_r = ref.step(tau, 0.001)
        x_p, nd_p = python.step(tau, 0.001)
        assert np.array_equal(x_f, x_p) and np.array_equal(nd_f, nd_p), 'compiled = Python'

        assert_close(fast.tau_applied, ref.tau_applied)
        assert_close(x_f, x_r)
        assert_close(nd_f, nd_r, 1e-10)
    assert_close(fast.acceleration(fast.x, np.ones(6)), ref.acceleration(ref.x, np.ones(6)),
                 1e-10)


@pytest.mark.parametrize('kind', ['lpnn', 'smc', 'pd'])
def test_controller_matches_matrix_form(kind):
    """Check Controller.update against the matrix form of the law over 200 steps."""
    sc = load_scenario('paper')
    cfg = sc.controller.with_changes(kind=kind)
    fast, anchor = make_controller(cfg), AnchorController(cfg)
    rng = np.random.default_rng(5)
    for k in range(200):
        eta = rng.normal(size=6) * np.array([3, 3, 3, 0.3, 0.3, 3])
        nu, nu_dot = rng.normal(size=6), rng.normal(size=6)
        eta_d, nu_d, nu_dot_d = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        dt = 0.001 if k else None
        o = fast.update(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d)
        tau, norms = anchor.update(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d)
        assert_close(o.tau, tau)
        if kind == 'lpnn':
            assert_close(o.weight_norms, norms)


def test_desired_to_body_matches_solve():
    """Check the analytic inverse of J against np.linalg.solve."""
    rng = np.random.default_rng(6)
    for _ in range(50):
        eta = rng.normal(size=6) * np.array([3, 3, 3, 0.5, 0.5, 3])
        a, b = rng.normal(size=6), rng.normal(size=6)
        for got, ref in zip(desired_to_body(eta, a, b), anchor_desired_to_body(eta, a, b)):
            assert_close(got, ref)
