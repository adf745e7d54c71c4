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
The pure numpy closed loop of a scenario, one vehicle (`run`) or N together (`run_batch`).

Both run `auv_nn_control.sim.loop.closed_loop` (the step sequence is documented there); the ROS
lock-step loop runs the same sequence over DDS and reproduces it.
"""

from dataclasses import dataclass
from operator import attrgetter
import time
from typing import Callable, Dict, Optional, Sequence, Union

from auv_nn_control.core.batch import BatchController, BatchGains
from auv_nn_control.core.controllers import (
    Controller, ControllerConfig, LPNNController, make_controller)
from auv_nn_control.core.supervisor import Supervisor, WATCHDOG_TIMEOUT
from auv_nn_control.sim.loop import BatchPlantIO, BatchStats, closed_loop, SinglePlantIO
from auv_nn_control.sim.scenario import Scenario, Sensing
from auv_sim.disturbances import OceanCurrent, parse_events, SensorNoise
from auv_sim.kinematics import DOF_NAMES
from auv_sim.sensors import IMU_SPECS, ImuModel
from auv_sim.simulator import Plant
from auv_sim.vehicle import GRAVITY, load_vehicle, Vehicle
import numpy as np

__all__ = ['RunResult', 'BatchResult', 'build_plant', 'run', 'run_batch', 'metrics',
           'DOF_NAMES', 'imu_model', 'imu_seed']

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


def scenario_events(scenario: Scenario) -> tuple:
    """Return the scheduled disturbances and faults of a scenario (`parse_events`)."""
    return parse_events(scenario.extra.get('disturbances'),
                        f'{scenario.path or scenario.name}: disturbances')


def imu_seed(seed: int) -> int:
    """Return the IMU's seed derived from a noise seed (a stream apart from the odometry's)."""
    return int(np.random.SeedSequence([int(seed), 1]).generate_state(1, np.uint64)[0] >> 1)


def imu_model(sensing: Sensing, seed) -> Optional[ImuModel]:
    """
    Return the IMU of ``sensing`` for the ``imu`` source (None for the others).

    ``seed`` is a noise seed, or one per run (a batch of IMUs, one generator each).
    """
    if sensing.accel_source != 'imu':
        return None
    seeds = [imu_seed(x) for x in seed] if np.ndim(seed) else imu_seed(seed)
    return ImuModel(IMU_SPECS[sensing.imu_noise], g=GRAVITY, seed=seeds)


def build_plant(scenario: Scenario, vehicle=None) -> Plant:
    """Build the plant of a scenario (the vehicle can be given to perturb it)."""
    v = vehicle if vehicle is not None else load_vehicle(scenario.vehicle)
    c = scenario.current
    events = scenario_events(scenario)
    return Plant(v, scenario.eta0, scenario.nu0,
                 current=OceanCurrent(c['v_c'], c['sigma'], c['time_constant'], c['seed']),
                 substeps=scenario.substeps, events=events)


def run(scenario: Scenario, kind: Optional[str] = None, dt: Optional[float] = None,
        duration: Optional[float] = None, controller: Optional[Controller] = None,
        plant: Optional[Plant] = None, progress: Optional[Callable[[float], None]] = None,
        watchdog_timeout: float = WATCHDOG_TIMEOUT) -> RunResult:
    """
    Run a scenario in pure numpy.

    The controller measures as the scenario's `Sensing` says: odometry noise, the IMU and the
    acceleration source (``scenario.sensing``).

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
    watchdog_timeout : float
        During a sensor dropout the last command is held until the last measurement is this
        old (s), then the wrench is zero, as in the controller node.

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
    n = int(round(duration / dt))
    out, record = _recorder(n, dt, plant, controller)
    sens = scenario.sensing
    io = SinglePlantIO(plant, SensorNoise(sens.noise_18, sens.noise_seed),
                       imu_model(sens, sens.noise_seed))
    t0 = time.perf_counter()
    closed_loop(io, controller.update, scenario.trajectory(), dt, n,
                Supervisor(watchdog_timeout), record,
                None if progress is None else (lambda k: progress(k / n)), sens.source())
    W = controller.W.copy() if isinstance(controller, LPNNController) else None
    return RunResult(scenario=scenario.name, kind=controller.kind, dt=dt, data=out,
                     wall_time=time.perf_counter() - t0, W_final=W)


#: Steps whose desired motion and law outputs the recorder of `run` writes at once.
RECORD_CHUNK = 250


def _recorder(n: int, dt: float, plant: Plant, controller: Controller) -> tuple:
    """
    Return the series of a run of ``n`` steps and the `closed_loop` observer filling them.

    The plant's state is written at each step; the desired motion and the controller's
    outputs, arrays made anew at each step, are kept and written `RECORD_CHUNK` steps at a
    time (and at the last step).
    """
    out = {k: np.zeros((n, 6)) for k in SERIES if k not in ('t', 'saturated')}
    out['t'] = np.arange(n) * dt
    out['saturated'] = np.zeros(n, dtype=bool)
    eta_s, nu_s, nu_dot_s, tau_s = (out[k] for k in ('eta', 'nu', 'nu_dot', 'tau'))
    keys = ('tau_cmd', 'u_ff', 'u_pd', 'u_nn', 'e', 's', 'weight_norms', 'saturated')
    kept = tuple(out[k] for k in ('eta_d', 'q_dot_d') + keys)
    law_of = attrgetter(*keys)
    zero, nan = np.zeros(6), np.full(6, np.nan)
    rows = []

    def record(k, t, truth, eta_d, q_dot_d, o, tau):
        eta = eta_s[k] = truth[0]
        nu_s[k], nu_dot_s[k] = truth[1], truth[2]
        tau_s[k] = plant.tau_applied
        if o is None:   # a dropout: the true error, no law
            e = eta - eta_d
            e[3:] = (e[3:] + np.pi) % (2.0 * np.pi) - np.pi
            rows.append((eta_d, q_dot_d, tau, zero, zero, zero, e, nan,
                         controller.weight_norms, False))
        else:
            rows.append((eta_d, q_dot_d, *law_of(o)))
        if len(rows) == RECORD_CHUNK or k == n - 1:
            k0 = k + 1 - len(rows)
            for series, column in zip(kept, zip(*rows)):
                series[k0:k + 1] = column
            rows.clear()
    return out, record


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


@dataclass
class BatchResult:
    """
    Summary of N closed-loop runs stepped together by `run_batch`.

    Attributes
    ----------
    scenario : str
    kinds : tuple of str
        The law of each run.
    dt : float
        Control period, s.
    steps : int
        Control steps per run.
    rms : ndarray, shape (N, 6)
        RMS tracking error per DOF after ``settle`` (as `metrics`).
    max_abs : ndarray, shape (N, 6)
        Largest |e| per DOF over the whole run.
    bounded : ndarray of bool, shape (N,)
        True when the run stayed finite and every |e| stayed below ``e_max``.
    W_final : ndarray, shape (N, 68, 6)
        Final LPNN weights (zeros for the other laws).
    wall_time : float
        s.

    """

    scenario: str
    kinds: tuple
    dt: float
    steps: int
    rms: np.ndarray
    max_abs: np.ndarray
    bounded: np.ndarray
    W_final: np.ndarray
    wall_time: float


def _per_run(name: str, value, n: int) -> list:
    items = list(value) if isinstance(value, (list, tuple)) else [value] * n
    if len(items) != n:
        raise ValueError(f'run_batch: {name} must have one entry per run ({n}), got '
                         f'{len(items)}')
    return items


def _batch_inputs(scenario: Scenario, vehicles, controller_configs, currents) -> tuple:
    """Return the vehicles, configs and the currents of some runs of `run_batch`, checked."""
    counts = [len(x) for x in (vehicles, controller_configs)
              if isinstance(x, (list, tuple))]
    if currents is not None and np.ndim(currents) == 2:
        counts.append(len(currents))
    n_runs = counts[0] if counts else 1
    if any(c != n_runs for c in counts):
        raise ValueError(f'run_batch: vehicles, controller_configs and currents must have the '
                         f'same number of runs, got {counts}')
    if vehicles is None:
        vehicles = load_vehicle(scenario.vehicle)
    vs = _per_run('vehicles', vehicles, n_runs)
    cfgs = _per_run('controller_configs',
                    scenario.controller if controller_configs is None else controller_configs,
                    n_runs)
    c = scenario.current
    if currents is None:  # the scenario's current, Gauss-Markov part and seed in every run
        v_c, sigma, tc, seed = c['v_c'], c['sigma'], c['time_constant'], c['seed']
    else:
        v_c, sigma, tc, seed = currents, 0.0, c['time_constant'], 0
    v_c = np.broadcast_to(np.asarray(v_c, dtype=float), (n_runs, 3))
    return vs, cfgs, lambda idx: OceanCurrent(v_c[idx], sigma, tc, [seed] * len(idx))


def run_batch(scenario: Scenario, vehicles: Union[None, Vehicle, Sequence[Vehicle]] = None,
              controller_configs: Union[None, ControllerConfig,
                                        Sequence[ControllerConfig]] = None,
              currents: Optional[np.ndarray] = None, dt: Optional[float] = None,
              duration: Optional[float] = None, settle: float = 0.0,
              e_max: float = 100.0) -> BatchResult:
    """
    Run N closed loops of one scenario together, each with its own vehicle, gains and current.

    The sequence of a step is that of `run`; the plant is `auv_sim.batch.BatchPlant` and the
    controllers `auv_nn_control.core.batch.BatchController` (one batch per law), with the
    scenario's sensing (the same noise seed in every run, as `run`).  Per run the result
    equals `run` with the same vehicle, config and constant current, to rounding.

    ``vehicles`` and ``controller_configs`` give one per run or one for all (the scenario's
    by default); ``currents`` (N, 3) or (3,) a constant NED current per run, m/s (by default
    the scenario's, Gauss-Markov part and seed alike in every run, as `run`); ``settle`` the
    seconds left out of the RMS errors; a run whose |e| exceeds ``e_max`` on any DOF (m or
    rad) is unbounded.
    """
    dt = scenario.dt if dt is None else float(dt)
    duration = scenario.duration if duration is None else float(duration)
    vs, cfgs, current_of = _batch_inputs(scenario, vehicles, controller_configs, currents)
    n_runs = len(vs)
    steps = int(round(duration / dt))
    out = {'rms': np.zeros((n_runs, 6)), 'max_abs': np.zeros((n_runs, 6)),
           'bounded': np.ones(n_runs, dtype=bool), 'W_final': np.zeros((n_runs, 68, 6))}
    kinds = tuple(c.kind for c in cfgs)
    t0 = time.perf_counter()
    for kind in sorted(set(kinds)):
        idx = [i for i, k in enumerate(kinds) if k == kind]
        sens, seeds = scenario.sensing, [scenario.sensing.noise_seed] * len(idx)
        io = BatchPlantIO([vs[i] for i in idx], scenario.eta0, scenario.nu0, scenario.substeps,
                          current_of(idx), events=scenario_events(scenario),
                          noise=SensorNoise(sens.noise_18, seeds), imu=imu_model(sens, seeds))
        ctrl = BatchController(BatchGains.from_configs([cfgs[i] for i in idx]))
        stats = BatchStats(len(idx), settle, true_error=False)
        with np.errstate(invalid='ignore', over='ignore', divide='ignore'):
            closed_loop(io, ctrl.update_rows, scenario.trajectory(), dt, steps,
                        Supervisor(WATCHDOG_TIMEOUT), stats, source=sens.source())
        r = stats.result(io, np.full(6, e_max), ctrl.W)
        for key, value in (('rms', r['rms']), ('max_abs', r['max_abs']),
                           ('bounded', r['bounded']), ('W_final', ctrl.W)):
            out[key][idx] = value
    return BatchResult(scenario=scenario.name, kinds=kinds, dt=dt, steps=steps,
                       wall_time=time.perf_counter() - t0, **out)
