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
Unit tests of the pd, smc and lpnn laws of docs/design.md section 2.

The centre piece is eq. (16): on a synthetic plant M_RB q_ddot = u + W*^T phi(q, q_dot,
q_ddot_prev), whose uncertainty lies in the span of the basis, the law (15) makes the combined
error obey M_RB s_dot = -K_PD s + (W* - W_hat)^T phi exactly, at any attitude.  The basis used
here is built with np.kron, independently of the module's reshape.
"""

import copy
import math
import pickle

from auv_nn_control.core.adaptation import AdaptationConfig
from auv_nn_control.core.controllers import (
    ControllerConfig, ControllerError, desired_to_earth, LPNNController, make_controller,
    PDController, SMCController)
from auv_sim.kinematics import J, J_dot
import numpy as np
import pytest

M_RB = np.array([30.48, 30.48, 30.48, 0.177, 3.45, 3.45])
ONES = np.ones(6)


@pytest.fixture
def rng() -> np.random.Generator:
    """Return a seeded generator."""
    return np.random.default_rng(5)


def phi_ref(q, q_dot, q_ddot) -> np.ndarray:
    """Return the paper's basis (27) built with np.kron."""
    G = np.array([math.sin(q[3]), math.sin(q[4]), math.cos(q[3]), math.cos(q[4])])
    return np.concatenate((q_ddot, q_dot, np.kron(q_dot, q_dot), G, np.kron(G, G)))


def full_config(kind: str, **changes) -> ControllerConfig:
    """Return a fully actuated, unlimited config with distinct gains per DOF."""
    args = {'kind': kind, 'm_rb': M_RB, 'lam': [0.5, 0.6, 0.7, 1.0, 1.1, 1.2],
            'k_pd': [200.0, 150.0, 120.0, 5.0, 300.0, 250.0],
            'k_rb': [600.0, 100.0, 100.0, 10.0, 50.0, 50.0],
            'boundary': [0.01, 0.0, 0.02, 0.0, 0.005, 0.005],
            'actuation_mask': ONES, 'tau_max': np.full(6, 1e12),
            'adaptation': AdaptationConfig(alpha=0.05)}
    args.update(changes)
    return ControllerConfig(**args)


def random_state(rng: np.random.Generator) -> dict:
    """Return earth-fixed actual and desired motions and their body-frame forms."""
    def pose():
        return np.concatenate((rng.normal(size=3), rng.uniform(-0.6, 0.6, 3)))
    q, q_d = pose(), pose()
    q_dot, q_dot_d = rng.normal(size=6), rng.normal(size=6)
    q_ddot, q_ddot_d = rng.normal(size=6), rng.normal(size=6)
    Jq, Jd = J(q), J(q_d)
    nu = np.linalg.solve(Jq, q_dot)
    nu_dot = np.linalg.solve(Jq, q_ddot - J_dot(q, nu) @ nu)
    nu_d = np.linalg.solve(Jd, q_dot_d)
    nu_dot_d = np.linalg.solve(Jd, q_ddot_d - J_dot(q_d, nu_d) @ nu_d)
    return {'q': q, 'q_dot': q_dot, 'q_ddot': q_ddot, 'q_d': q_d, 'q_dot_d': q_dot_d,
            'q_ddot_d': q_ddot_d, 'args': (q, nu, nu_dot, q_d, nu_d, nu_dot_d)}


@pytest.mark.parametrize('seed', range(5))
def test_error_dynamics_obey_eq_16_on_a_synthetic_plant(seed):
    """Check M_RB s_dot = -K_PD s + (W* - W_hat)^T phi after one step of the lpnn law."""
    rng = np.random.default_rng(100 + seed)
    cfg = full_config('lpnn')
    ctrl = make_controller(cfg)
    W_hat = 0.1 * rng.normal(size=(68, 6))
    W_star = 0.1 * rng.normal(size=(68, 6))
    ctrl.set_weights(W_hat)
    st = random_state(rng)
    q, q_dot, q_ddot_prev = st['q'], st['q_dot'], st['q_ddot']
    out = ctrl.update(0.01, *st['args'])
    # The generalised force in eta coordinates, from the body wrench tau = J^T u.
    u = np.linalg.solve(J(q).T, out.tau_cmd)
    phi = phi_ref(q, q_dot, q_ddot_prev)
    q_ddot = (u + W_star.T @ phi) / M_RB  # the synthetic plant
    lam, k_pd = cfg.lam, cfg.k_pd
    e = q - st['q_d']
    e_dot = q_dot - st['q_dot_d']
    s = e_dot + lam * e
    s_dot = (q_ddot - st['q_ddot_d']) + lam * e_dot
    lhs = M_RB * s_dot
    rhs = -k_pd * s + (W_star - W_hat).T @ phi
    assert np.allclose(lhs, rhs, rtol=1e-9, atol=1e-9 * np.max(np.abs(rhs)))
    assert np.allclose(out.s, s, atol=1e-12)
    assert np.allclose(out.q_ddot, q_ddot_prev, atol=1e-12)
    # Then eq. (17), sampled exactly: W <- e^(-a dt) W + (1 - e^(-a dt)) / a phi s^T.
    d = math.exp(-0.05 * 0.01)
    assert out.adapted
    assert np.allclose(ctrl.W, d * W_hat + (1 - d) / 0.05 * np.outer(phi, s), rtol=1e-10)


def test_lpnn_learns_the_synthetic_uncertainty():
    """
    Check that on the synthetic plant lpnn tracks better than pd (same gains, 60 s).

    The uncertainty (gravity-like terms in G, linear damping) and K_PD scale with M_RB, so
    every DOF sees about 1 m/s^2 of unmodelled acceleration and a 2 rad/s PD pole.  Measured:
    RMS error norm over the last 30 s 0.13 (lpnn) against 0.70 (pd).
    """
    rng = np.random.default_rng(42)
    W_star = np.zeros((68, 6))
    W_star[48:52] = 0.5 * rng.normal(size=(4, 6)) * M_RB  # gravity-like terms in G
    W_star[6:12] = np.diag(-0.5 * M_RB)  # linear damping
    dt, n = 0.01, 6000
    rms = {}
    for kind in ('pd', 'lpnn'):
        ctrl = make_controller(full_config(kind, k_pd=2.0 * M_RB,
                                           adaptation=AdaptationConfig(alpha=0.01)))
        q, q_dot, q_ddot = np.zeros(6), np.zeros(6), np.zeros(6)
        err = []
        for k in range(n):
            t = k * dt
            q_d = np.array([math.sin(0.5 * t), 0.5 * math.cos(0.3 * t), 0.0, 0.1 * math.sin(t),
                            0.1 * math.sin(0.7 * t), 0.2 * math.sin(0.2 * t)])
            q_dot_d = np.array([0.5 * math.cos(0.5 * t), -0.15 * math.sin(0.3 * t), 0.0,
                                0.1 * math.cos(t), 0.07 * math.cos(0.7 * t),
                                0.04 * math.cos(0.2 * t)])
            q_ddot_d = np.array([-0.25 * math.sin(0.5 * t), -0.045 * math.cos(0.3 * t), 0.0,
                                 -0.1 * math.sin(t), -0.049 * math.sin(0.7 * t),
                                 -0.008 * math.sin(0.2 * t)])
            Jq, Jd = J(q), J(q_d)
            nu = np.linalg.solve(Jq, q_dot)
            nu_dot = np.linalg.solve(Jq, q_ddot - J_dot(q, nu) @ nu)
            nu_d = np.linalg.solve(Jd, q_dot_d)
            nu_dot_d = np.linalg.solve(Jd, q_ddot_d - J_dot(q_d, nu_d) @ nu_d)
            out = ctrl.update(dt if k else None, q, nu, nu_dot, q_d, nu_d, nu_dot_d)
            u = np.linalg.solve(Jq.T, out.tau)
            q_ddot = (u + W_star.T @ phi_ref(q, q_dot, q_ddot)) / M_RB
            q_dot = q_dot + dt * q_ddot  # semi-implicit Euler
            q = q + dt * q_dot
            if t >= 30.0:
                err.append(q - q_d)
        rms[kind] = np.sqrt(np.mean(np.square(err), axis=0))
    assert np.all(np.isfinite(rms['lpnn']))
    assert np.linalg.norm(rms['lpnn']) < 0.5 * np.linalg.norm(rms['pd'])


@pytest.mark.parametrize('kind', ['pd', 'smc', 'lpnn'])
def test_output_decomposes_as_J_transpose_of_the_terms(kind, rng):
    """Check tau_cmd = mask * J^T (u_ff + u_pd + u_nn) and each term's formula (paper mask)."""
    cfg = ControllerConfig(kind=kind, tau_max=[40.0, 0.0, 0.0, 0.0, 2.0, 2.0])
    ctrl = make_controller(cfg)
    if kind == 'lpnn':
        W = 0.01 * rng.normal(size=(68, 6))
        ctrl.set_weights(W)
    for _ in range(10):
        st = random_state(rng)
        out = ctrl.update(None, *st['args'])
        q, q_dot = st['q'], st['q_dot']
        e = q - st['q_d']
        e_dot = q_dot - st['q_dot_d']
        s = e_dot + cfg.lam * e
        assert np.allclose(out.e, e, atol=1e-12)
        assert np.allclose(out.s, s, atol=1e-12)
        assert np.allclose(out.q_dot, q_dot, atol=1e-12)
        assert np.allclose(out.u_ff, cfg.m_rb * (st['q_ddot_d'] - cfg.lam * e_dot), atol=1e-10)
        assert np.allclose(out.u_pd, -cfg.k_pd * s, atol=1e-10)
        if kind == 'pd':
            u_nn = np.zeros(6)
        elif kind == 'smc':
            u_nn = -cfg.k_rb * np.clip(np.where(cfg.boundary > 0, s / np.where(
                cfg.boundary > 0, cfg.boundary, 1.0), np.sign(s)), -1.0, 1.0)
        else:
            u_nn = -W.T @ phi_ref(q, q_dot, st['q_ddot'])
        assert np.allclose(out.u_nn, u_nn, atol=1e-10)
        tau_cmd = np.array([1.0, 0, 0, 0, 1, 1]) * (J(q).T @ (out.u_ff + out.u_pd + u_nn))
        assert np.allclose(out.tau_cmd, tau_cmd, atol=1e-9)
        assert np.all(out.tau_cmd[1:4] == 0.0)
        assert np.allclose(out.tau, np.clip(tau_cmd, -cfg.tau_max, cfg.tau_max), atol=1e-9)
        assert out.saturated == bool(np.any(np.abs(tau_cmd) > cfg.tau_max))


def test_saturation_flag_and_clipping():
    """Check a large error clips tau to tau_max and raises the saturated flag."""
    ctrl = make_controller(ControllerConfig(kind='pd'))
    z = np.zeros(6)
    out = ctrl.update(None, z, z, z, np.array([100.0, 0, 0, 0, 0, 0]), z, z)
    assert out.tau_cmd[0] == pytest.approx(200.0 * 0.5 * 100.0)  # -K s, s = lam e = -50
    assert out.tau[0] == 1000.0 and out.saturated
    out = ctrl.update(None, z, z, z, np.array([0.1, 0, 0, 0, 0, 0]), z, z)
    assert out.tau[0] == pytest.approx(10.0) and not out.saturated


def test_smc_boundary_layer_and_sign():
    """Check -K_rb sat(s / Phi): linear inside the layer, K_rb outside, sign(s) for Phi = 0."""
    ctrl = make_controller(full_config('smc', k_pd=np.zeros(6)))
    z = np.zeros(6)
    # At zero attitude with e = 0 and q_dot_d = 0, s = q_dot = nu.
    s = np.array([0.005, -0.3, 0.05, 0.0, -0.001, 0.5])
    out = ctrl.update(None, z, s, z, z, z, z)
    assert np.allclose(out.s, s, atol=1e-15)
    # K_rb = [600, 100, 100, 10, 50, 50], Phi = [0.01, 0, 0.02, 0, 0.005, 0.005]:
    expected = [-600.0 * 0.5, 100.0, -100.0, 0.0, -50.0 * -0.2, -50.0]
    assert np.allclose(out.u_nn, expected, atol=1e-12)
    assert np.allclose(out.tau_cmd, out.u_ff + out.u_nn, atol=1e-12)
    out = ctrl.update(None, z, -s, z, z, z, z)
    assert np.allclose(out.u_nn, -np.array(expected), atol=1e-12)


def test_reset_clears_state_and_keeps_configuration(rng):
    """Check reset zeroes the weights and step count, keeps config, and the output recovers."""
    cfg = ControllerConfig(kind='lpnn')
    ctrl = make_controller(cfg)
    fresh = make_controller(cfg)
    st = random_state(rng)
    ctrl.set_weights(rng.normal(size=(68, 6)))
    for _ in range(5):
        ctrl.update(0.01, *st['args'])
    assert ctrl.steps == 5
    ctrl.reset()
    assert ctrl.steps == 0
    assert np.array_equal(ctrl.W, np.zeros((68, 6)))
    assert ctrl.config is cfg
    a, b = ctrl.update(0.01, *st['args']), fresh.update(0.01, *st['args'])
    assert np.array_equal(a.tau, b.tau) and np.any(a.tau != 0.0)
    assert np.array_equal(ctrl.W, fresh.W)
    pd = make_controller(ControllerConfig(kind='pd'))
    pd.update(None, *st['args'])
    pd.reset()
    assert pd.steps == 0 and pd.config.kind == 'pd'


def test_configure_changes_gains_next_step_and_keeps_weights(rng):
    """Check configure() takes effect at the next step and keeps the learnt weights."""
    cfg = ControllerConfig(kind='lpnn')
    ctrl = make_controller(cfg)
    W = rng.normal(size=(68, 6))
    ctrl.set_weights(W)
    st = random_state(rng)
    new_k = np.array([50.0, 0.0, 0.0, 0.0, 30.0, 30.0])
    ctrl.configure(cfg.with_changes(k_pd=new_k, adaptation=AdaptationConfig(alpha=0.5)))
    assert np.array_equal(ctrl.W, W)
    out = ctrl.update(0.01, *st['args'])
    assert np.allclose(out.u_pd, -new_k * out.s, atol=1e-12)
    assert np.allclose(out.u_nn, -W.T @ phi_ref(st['q'], st['q_dot'], st['q_ddot']), atol=1e-10)
    d = math.exp(-0.5 * 0.01)  # the new alpha is used
    phi = phi_ref(st['q'], st['q_dot'], st['q_ddot'])
    assert np.allclose(ctrl.W, d * W + (1 - d) / 0.5 * np.outer(phi, out.s), rtol=1e-10)


@pytest.mark.parametrize('kind, other', [('lpnn', 'pd'), ('pd', 'smc'), ('smc', 'lpnn')])
def test_configure_with_a_different_kind_raises(kind, other):
    """Check configure() refuses a config of another law and keeps the old one."""
    cfg = ControllerConfig(kind=kind)
    ctrl = make_controller(cfg)
    with pytest.raises(ControllerError, match='kind'):
        ctrl.configure(ControllerConfig(kind=other))
    assert ctrl.config is cfg


@pytest.mark.parametrize('dt', [None, 0.0, -0.01, 0.51, 10.0, float('nan')])
def test_missing_or_bad_dt_skips_adaptation(dt, rng):
    """Check dt None, <= 0, NaN or > dt_max (0.5 s) computes the output without adapting."""
    ctrl = make_controller(ControllerConfig(kind='lpnn', dt_max=0.5))
    W = rng.normal(size=(68, 6))
    ctrl.set_weights(W)
    st = random_state(rng)
    out = ctrl.update(dt, *st['args'])
    assert not out.adapted
    assert np.array_equal(ctrl.W, W)
    assert np.all(np.isfinite(out.tau))
    out = ctrl.update(0.5, *st['args'])  # dt = dt_max is a valid sample
    assert out.adapted and not np.array_equal(ctrl.W, W)


def test_set_weights_validates_and_copies(rng):
    """Check set_weights rejects a wrong shape, NaN and inf, and copies what it accepts."""
    ctrl = make_controller(ControllerConfig(kind='lpnn'))
    for bad in (np.zeros((6, 68)), np.zeros(68 * 6), np.zeros((67, 6))):
        with pytest.raises(ControllerError, match='shape'):
            ctrl.set_weights(bad)
    for value in (float('nan'), float('inf')):
        W = np.zeros((68, 6))
        W[3, 2] = value
        with pytest.raises(ControllerError, match='finite'):
            ctrl.set_weights(W)
    assert np.array_equal(ctrl.W, np.zeros((68, 6)))
    W = rng.normal(size=(68, 6))
    ctrl.set_weights(W)
    W[0, 0] = 1e6
    assert ctrl.W[0, 0] != 1e6
    assert np.allclose(ctrl.weight_norms, np.linalg.norm(ctrl.W, axis=0))


def test_weight_norms_follow_the_weights_and_are_read_only(rng):
    """Check weight_norms are those of the present W after set_weights and after a step."""
    ctrl = make_controller(ControllerConfig(kind='lpnn'))
    W = rng.normal(size=(68, 6))
    ctrl.set_weights(W)
    assert np.allclose(ctrl.weight_norms, np.linalg.norm(W, axis=0), rtol=1e-14)
    out = ctrl.update(0.01, *random_state(rng)['args'])
    assert out.adapted and not np.allclose(out.weight_norms, np.linalg.norm(W, axis=0))
    assert np.allclose(out.weight_norms, np.linalg.norm(ctrl.W, axis=0), rtol=1e-14)
    with pytest.raises(ValueError):
        out.weight_norms[0] = 1.0   # shared by the outputs of the steps until W changes


def test_finite_weights_whose_norms_overflow_are_adapted(rng):
    """Check weights of finite entries but an overflowing norm are adapted, not rejected."""
    ctrl = make_controller(ControllerConfig(kind='lpnn'))
    W = np.full((68, 6), 1e200)
    ctrl.set_weights(W)
    with np.errstate(over='ignore'):
        out = ctrl.update(0.01, *random_state(rng)['args'])
    assert out.adapted and ctrl.rejected_updates == 0
    assert np.all(np.isfinite(ctrl.W)) and not np.array_equal(ctrl.W, W)
    assert np.all(np.isinf(out.weight_norms))


@pytest.mark.parametrize('duplicate', [copy.deepcopy, lambda c: pickle.loads(pickle.dumps(c))])
def test_a_copied_controller_steps_as_the_original(duplicate, rng):
    """Check a deep or pickled copy fills its own basis and steps exactly as the original."""
    ctrl = make_controller(full_config('lpnn'))
    states = [random_state(rng) for _ in range(3)]
    for st in states:
        ctrl.update(0.01, *st['args'])
    twin = duplicate(ctrl)
    for st in states[::-1]:
        a, b = ctrl.update(0.01, *st['args']), twin.update(0.01, *st['args'])
        assert np.array_equal(a.tau, b.tau) and np.array_equal(a.u_nn, b.u_nn)
        assert np.array_equal(twin.phi, ctrl.phi) and np.array_equal(twin.W, ctrl.W)
        assert np.allclose(twin.phi, phi_ref(st['q'], a.q_dot, a.q_ddot), rtol=1e-12)


@pytest.mark.parametrize('kind', ['lpnn', 'smc', 'pd'])
@pytest.mark.parametrize('depth_kp', [0.0, 0.2])
def test_given_earth_form_of_the_desired_motion_gives_the_same_step(kind, depth_kp, rng):
    """Check update with earth_d = desired_to_earth(...) equals the step that converts."""
    cfg = full_config(kind, depth_kp=depth_kp, depth_kd=0.1)
    a, b = make_controller(cfg), make_controller(cfg)
    for dt in (None, 0.01, 0.01):
        st = random_state(rng)
        eta_d, nu_d, nu_dot_d = st['args'][3:]
        earth_d = desired_to_earth(eta_d, nu_d, nu_dot_d)
        oa, ob = a.update(dt, *st['args']), b.update(dt, *st['args'], earth_d=earth_d)
        for key in ('tau', 'tau_cmd', 'u_ff', 'u_pd', 'u_nn', 'e', 's', 'weight_norms'):
            assert np.array_equal(getattr(oa, key), getattr(ob, key)), key
        assert np.array_equal(earth_d[0], desired_to_earth(eta_d, nu_d, nu_dot_d)[0])
    assert np.array_equal(getattr(a, 'W', 0.0), getattr(b, 'W', 0.0))
    other = make_controller(cfg).update(None, *st['args'], earth_d=(earth_d[0] + 0.1, earth_d[1]))
    assert not np.allclose(other.s, oa.s)   # the given earth form is the one used


def test_make_controller_builds_each_kind():
    """Check make_controller returns the class of config.kind and the paper defaults (30)."""
    assert isinstance(make_controller(ControllerConfig(kind='pd')), PDController)
    assert isinstance(make_controller(ControllerConfig(kind='smc')), SMCController)
    assert isinstance(make_controller(ControllerConfig(kind='lpnn')), LPNNController)
    cfg = ControllerConfig()
    assert np.array_equal(cfg.lam, [0.5, 0.5, 0.5, 1, 1, 1])
    assert np.array_equal(cfg.k_pd, [200, 0, 0, 0, 300, 300])
    assert np.array_equal(cfg.k_rb, [600, 0, 0, 0, 50, 50])
    assert np.array_equal(cfg.boundary, [0.01, 0, 0, 0, 0.005, 0.005])
    assert np.array_equal(cfg.actuation_mask, [1, 0, 0, 0, 1, 1])


@pytest.mark.parametrize('changes, field', [
    ({'kind': 'pid'}, 'kind'),
    ({'lam': [0.5] * 5}, 'lam'),
    ({'k_pd': [1.0] * 7}, 'k_pd'),
    ({'m_rb': [30.0] * 3}, 'm_rb'),
    ({'tau_max': [[1.0] * 6] * 2}, 'tau_max'),
    ({'k_pd': [200.0, 0.0, 0.0, 0.0, -300.0, 300.0]}, 'k_pd'),
    ({'k_rb': [-1.0, 0, 0, 0, 0, 0]}, 'k_rb'),
    ({'boundary': [-0.01, 0, 0, 0, 0, 0]}, 'boundary'),
    ({'tau_max': [-1.0, 0, 0, 0, 0, 0]}, 'tau_max'),
    ({'lam': [0.5, 0.5, 0.0, 1.0, 1.0, 1.0]}, 'lam'),
    ({'lam': [0.5, 0.5, -0.5, 1.0, 1.0, 1.0]}, 'lam'),
    ({'lam': [0.5, 0.5, float('nan'), 1.0, 1.0, 1.0]}, 'lam'),
    ({'m_rb': [30.0, 30.0, 30.0, 0.0, 3.0, 3.0]}, 'm_rb'),
    ({'actuation_mask': [1, 0, 0, 0, 0.5, 1]}, 'actuation_mask'),
    ({'dt_max': 0.0}, 'dt_max'),
    ({'dt_max': float('inf')}, 'dt_max'),
    ({'adaptation': {'alpha': 0.1}}, 'adaptation'),
])
def test_controller_config_rejects_bad_values(changes, field):
    """Check ControllerConfig (and with_changes) raise ControllerError naming the field."""
    with pytest.raises(ControllerError, match=field):
        ControllerConfig(**changes)
    with pytest.raises(ControllerError, match=field):
        ControllerConfig().with_changes(**changes)
    assert issubclass(ControllerError, ValueError)


def test_update_does_not_modify_inputs(rng):
    """Check update leaves its input arrays untouched (angles are wrapped in a copy)."""
    ctrl = make_controller(ControllerConfig(kind='lpnn'))
    st = random_state(rng)
    args = list(st['args'])
    args[0] = args[0].copy()
    args[0][5] = 3.0
    args[3] = args[3].copy()
    args[3][5] = -3.0  # e_psi = 6 rad wraps to 6 - 2 pi
    copies = [a.copy() for a in args]
    out = ctrl.update(0.01, *args)
    for a, c in zip(args, copies):
        assert np.array_equal(a, c)
    assert out.e[5] == pytest.approx(6.0 - 2.0 * math.pi)


def masked(config: ControllerConfig, on: bool = True) -> ControllerConfig:
    """Return ``config`` with masked adaptation switched on or off."""
    a = config.adaptation
    return config.with_changes(adaptation=AdaptationConfig(
        law=a.law, alpha=a.alpha, gamma=a.gamma, w_max=a.w_max, dead_zone=a.dead_zone,
        freeze_on_saturation=a.freeze_on_saturation, method=a.method, mask_unactuated=on))


REMUS_MASK = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 1.0])


def test_masked_adaptation_is_the_projection_of_design_2_1(rng):
    """W_dot = phi (J B J^-1 s)^T: J and its inverse as matrices, at random attitudes."""
    cfg = full_config('lpnn', actuation_mask=REMUS_MASK,
                      adaptation=AdaptationConfig(alpha=0.0, method='euler'))
    for _ in range(20):
        eta = rng.normal(size=6) * np.array([3.0, 3.0, 3.0, 0.5, 0.5, 3.0])
        args = (eta, rng.normal(size=6), rng.normal(size=6), rng.normal(size=6),
                rng.normal(size=6), rng.normal(size=6))
        c = make_controller(masked(cfg))
        o = c.update(0.01, *args)
        Jm = J(eta)
        s_w = Jm @ (REMUS_MASK * np.linalg.solve(Jm, o.s))
        np.testing.assert_allclose(c.W, 0.01 * np.outer(c.phi, s_w), rtol=1e-12, atol=1e-15)
        # P^T is a projection: masking twice changes nothing; the unmasked law adapts on s
        P_T = Jm @ np.diag(REMUS_MASK) @ np.linalg.inv(Jm)
        np.testing.assert_allclose(P_T @ s_w, s_w, atol=1e-12)
        free = make_controller(masked(cfg, False))
        free.update(0.01, *args)
        np.testing.assert_allclose(free.W, 0.01 * np.outer(free.phi, o.s), rtol=1e-12)


def test_masked_adaptation_keeps_unactuated_columns_at_zero_when_level(rng):
    """At level attitude on heading 0 the y, z and roll columns of W_hat stay exactly 0."""
    c = make_controller(masked(full_config('lpnn', actuation_mask=REMUS_MASK)))
    for k in range(200):
        eta = np.concatenate((rng.normal(size=3) * 3.0, [0.0, 0.0, 0.0]))
        o = c.update(0.01, eta, rng.normal(size=6), rng.normal(size=6), rng.normal(size=6),
                     rng.normal(size=6), rng.normal(size=6))
    assert np.all(o.weight_norms[[1, 2, 3]] == 0.0)
    assert np.all(o.weight_norms[[0, 4, 5]] > 0.1)
    # a fully actuated vehicle: the mask is the identity, the law is the paper's
    cfg = full_config('lpnn')
    a, b = make_controller(masked(cfg)), make_controller(masked(cfg, False))
    for k in range(20):
        args = [rng.normal(size=6) for _ in range(6)]
        a.update(0.01, *args)
        b.update(0.01, *args)
    np.testing.assert_allclose(a.W, b.W, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('name', ['paper', 'paper_remus100_buoyant'])
def test_masked_adaptation_on_remus_keeps_tracking_and_stops_f_hat_z(name):
    """
    Closed loop, masked against unmasked: x and pitch RMS within 3 %, f_hat_z stops growing.

    The y and roll columns stay exactly zero (heading 0, no roll); the z column is driven by
    -sin(theta) times the surge drive, so it stays of the order of the pitch (design 2.1).
    """
    from auv_nn_control.sim.scenario import load_scenario
    from auv_nn_control.sim.simulation import metrics, run
    sc = load_scenario(name)
    assert sc.controller.adaptation.mask_unactuated   # on in the shipped REMUS scenarios
    out = {}
    for on in (False, True):
        r = run(sc.with_changes(controller=masked(sc.controller, on)), dt=0.005, duration=20.0)
        d = r.data
        late = d['t'] >= 10.0
        out[on] = (np.array(metrics(r)['rms']), d['weight_norms'][-1],
                   float(np.sqrt(np.mean(d['u_nn'][late, 2] ** 2))),
                   float(np.max(np.abs(np.sin(d['eta'][:, 4])))))
    (rms0, wn0, fz0, _), (rms1, wn1, fz1, sin_theta) = out[False], out[True]
    np.testing.assert_allclose(rms1[[0, 4]], rms0[[0, 4]], rtol=0.03)
    assert wn1[1] == 0.0 and wn1[3] == 0.0
    assert wn1[2] < 0.02 * wn0[2] and wn1[2] <= 2.0 * sin_theta * wn1[0]
    assert fz1 < 0.01 * fz0
