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
The pure numpy closed loop: plant + controller + trajectory, sampled-data.

Each step k at ``t_k = k dt``:

1. the trajectory gives the desired motion at t_k (sent in body form, as on the topic);
2. the controller reads the plant's eta, nu and nu_dot at t_k (nu_dot evaluated at the
   state under the previous wrench: one sample old) and computes tau_k, with
   ``dt = None`` on the first step (no adaptation without an elapsed time);
3. the plant integrates over [t_k, t_k + dt] with tau_k held.

The ROS lock-step loop runs the same sequence over DDS and reproduces this loop.
"""

from dataclasses import dataclass
import time
from typing import Callable, Dict, Optional

from auv_nn_control.controllers import (
    Controller, desired_to_body, LPNNController, make_controller)
from auv_nn_control.scenario import Scenario
from auv_sim.disturbances import OceanCurrent
from auv_sim.simulator import Plant
from auv_sim.vehicle import load_vehicle
import numpy as np

__all__ = ['RunResult', 'build_plant', 'run', 'metrics', 'DOF_NAMES']

DOF_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
SERIES = ('t', 'eta', 'nu', 'nu_dot', 'eta_d', 'q_dot_d', 'tau', 'tau_cmd', 'u_ff', 'u_pd',
          'u_nn', 'e', 's', 'weight_norms', 'saturated')


@dataclass
class RunResult:
    """Time series of one closed-loop run (arrays with time along axis 0) and its metadata."""

    scenario: str
    kind: str
    dt: float
    data: Dict[str, np.ndarray]
    wall_time: float
    W_final: Optional[np.ndarray] = None

    def save_npz(self, path: str) -> None:
        """Write the series to a compressed ``.npz`` file."""
        extra = {} if self.W_final is None else {'W_final': self.W_final}
        np.savez_compressed(path, scenario=self.scenario, kind=self.kind, dt=self.dt,
                            **self.data, **extra)


def build_plant(scenario: Scenario, vehicle=None) -> Plant:
    """Build the plant of a scenario (the vehicle can be given to perturb it)."""
    v = vehicle if vehicle is not None else load_vehicle(scenario.vehicle)
    c = scenario.current
    return Plant(v, scenario.eta0, scenario.nu0,
                 current=OceanCurrent(c['v_c'], c['sigma'], c['time_constant'], c['seed']),
                 substeps=scenario.substeps)


def run(scenario: Scenario, kind: Optional[str] = None, dt: Optional[float] = None,
        duration: Optional[float] = None, controller: Optional[Controller] = None,
        plant: Optional[Plant] = None, progress: Optional[Callable[[float], None]] = None,
        ) -> RunResult:
    """
    Run a scenario in pure numpy.

    Parameters
    ----------
    scenario : Scenario
        The scenario to run.
    kind : str, optional
        Override the controller law (``lpnn``, ``smc``, ``pd``).
    dt : float, optional
        Override the control period, s.
    duration : float, optional
        Override the duration, s.
    controller, plant : optional
        Pre-built objects (their state is used as is).
    progress : callable, optional
        Called with the completed fraction about every 2 % of the run.

    Returns
    -------
    RunResult

    """
    dt = scenario.dt if dt is None else float(dt)
    duration = scenario.duration if duration is None else float(duration)
    if controller is None:
        cfg = scenario.controller if kind is None else scenario.controller.with_changes(kind=kind)
        controller = make_controller(cfg)
    plant = plant if plant is not None else build_plant(scenario)
    traj = scenario.trajectory()
    n = int(round(duration / dt))
    out = {k: np.zeros((n, 6)) for k in SERIES if k not in ('t', 'saturated')}
    out['t'] = np.arange(n) * dt
    out['saturated'] = np.zeros(n, dtype=bool)
    every = max(1, n // 50)
    t0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        eta_d, q_dot_d, q_ddot_d = traj.sample(t)
        nu_d, nu_dot_d = desired_to_body(eta_d, q_dot_d, q_ddot_d)
        eta, nu, nu_dot = plant.x[:6], plant.x[6:], plant.nu_dot
        o = controller.update(dt if k else None, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d)
        out['eta'][k] = eta
        out['nu'][k] = nu
        out['nu_dot'][k] = nu_dot
        out['eta_d'][k] = eta_d
        out['q_dot_d'][k] = q_dot_d
        out['tau_cmd'][k] = o.tau_cmd
        out['u_ff'][k] = o.u_ff
        out['u_pd'][k] = o.u_pd
        out['u_nn'][k] = o.u_nn
        out['e'][k] = o.e
        out['s'][k] = o.s
        out['weight_norms'][k] = o.weight_norms
        out['saturated'][k] = o.saturated
        plant.step(o.tau, dt)
        out['tau'][k] = plant.tau_applied
        if progress is not None and (k + 1) % every == 0:
            progress((k + 1) / n)
    W = controller.W.copy() if isinstance(controller, LPNNController) else None
    return RunResult(scenario=scenario.name, kind=controller.kind, dt=dt, data=out,
                     wall_time=time.perf_counter() - t0, W_final=W)


def metrics(result: RunResult, settle: float = 0.0) -> dict:
    """
    Summarise a run: per-DOF RMS and max |e|, peak |tau|, final ||W_hat||_F.

    Parameters
    ----------
    result : RunResult
        A finished run.
    settle : float
        Ignore the first ``settle`` seconds for the error statistics.

    """
    d = result.data
    sel = d['t'] >= settle
    e = d['e'][sel]
    W = result.W_final
    return {
        'kind': result.kind,
        'dt': result.dt,
        'rms': np.sqrt(np.mean(e * e, axis=0)).tolist(),
        'max': np.max(np.abs(e), axis=0).tolist(),
        'tau_peak': np.max(np.abs(d['tau']), axis=0).tolist(),
        'w_norm': float(np.linalg.norm(W)) if W is not None else 0.0,
        's_max': float(np.max(np.linalg.norm(d['s'], axis=1))),
        'saturated_fraction': float(np.mean(d['saturated'])),
        'finite': bool(np.all(np.isfinite(d['eta'])) and np.all(np.isfinite(d['tau']))),
        'steps_per_s': len(d['t']) / result.wall_time if result.wall_time > 0 else float('nan'),
    }
