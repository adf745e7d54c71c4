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

"""The depth-by-pitch outer loop lets the underactuated, buoyant REMUS hold depth."""

from auv_nn_control.controllers import ControllerConfig, ControllerError, make_controller
from auv_nn_control.scenario import load_scenario
from auv_nn_control.simulation import run
import numpy as np
import pytest


def test_desired_pitch_sign_and_limit():
    """A vehicle too deep (NED z larger) gets a nose-up desired pitch, saturated."""
    cfg = ControllerConfig(kind='pd', depth_kp=0.5, depth_kd=0.0, pitch_max=0.3)
    c = make_controller(cfg)
    z = np.zeros(6)
    nu = np.array([2.0, 0, 0, 0, 0, 0.0])
    deep = np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    out = c.update(None, deep, nu, z, z, nu, z)
    assert out.e[4] == pytest.approx(0.0 - 0.5 * 0.2)   # theta - theta_d, theta_d = +0.1
    out = c.update(None, deep * 10, nu, z, z, nu, z)
    assert out.e[4] == pytest.approx(-0.3)              # saturated at pitch_max


def test_off_by_default_and_validated():
    """Zero depth gains leave the law unchanged; negative gains are refused."""
    assert not ControllerConfig().depth_by_pitch
    with pytest.raises(ControllerError, match='depth_kp'):
        ControllerConfig(depth_kp=-1.0)
    with pytest.raises(ControllerError, match='pitch_max'):
        ControllerConfig(pitch_max=2.0)


def test_buoyant_remus_holds_depth():
    """With the outer loop the depth error settles; without it the buoyant vehicle drifts."""
    with_loop = load_scenario('remus100_depth_by_pitch')
    without = with_loop.with_changes(
        controller=with_loop.controller.with_changes(depth_kp=0.0, depth_kd=0.0))
    a = run(with_loop, dt=0.01, duration=40.0).data
    b = run(without, dt=0.01, duration=40.0).data
    late = a['t'] >= 30.0
    assert abs(a['e'][0, 2]) == pytest.approx(2.0)
    assert np.max(np.abs(a['e'][late, 2])) < 0.25
    drift = np.abs(b['e'][late, 2])
    assert drift[-1] > 0.5 and drift[-1] > drift[0] + 0.5   # still rising through z_d


def test_batched_core_refuses_depth_by_pitch():
    """The batched core has no outer loop and says so instead of ignoring the gains."""
    from auv_nn_control.batch import BatchGains
    with pytest.raises(ControllerError, match='depth'):
        BatchGains.from_configs([ControllerConfig(depth_kp=0.5)])
