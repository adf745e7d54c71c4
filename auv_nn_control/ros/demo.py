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
``auv-nn demo``: the whole closed loop over ROS 2 in one process, lock-step, into a bag.

The nodes run on one executor in their own rclpy Context, talking over DDS like separate
processes would; ``auv-nn params`` writes the params files that run them as processes.
"""

import math
import os
import time
from typing import Dict, Optional

from auv_nn_control.sim.scenario import load_scenario, Scenario, scenario_dir
import numpy as np

__all__ = ['IN_PROCESS', 'LockstepRun', 'RunError', 'node_parameters', 'run_lockstep', 'start_run',
           'register_cli']

#: Events `LockstepRun.spin` serves between two looks at the context and the clock.
_EVENTS = 50
#: The loop's topics of every step, which the demo's recorder takes at their publishers
#: (`RecorderNode.record_in_process`), as it takes the controller's telemetry: one publish
#: each, no DDS delivery and no executor callback for the recorder.
IN_PROCESS = ('/odom', '/accel', '/clock', '/trajectory', '/wrench')


def node_parameters(sc: Scenario, kind: Optional[str] = None, dt: Optional[float] = None,
                    duration: Optional[float] = None) -> Dict[str, Dict]:
    """Return ``{'plant': {...}, 'controller': {...}, 'trajectory': {...}}`` for a scenario."""
    from auv_nn_control.ros.controller_params import params_from_config
    dt = sc.dt if dt is None else dt
    duration = sc.duration if duration is None else duration
    cfg = sc.controller if kind is None else sc.controller.with_changes(kind=kind)
    c = sc.current
    plant = {
        'vehicle': sc.vehicle, 'eta0': sc.eta0.tolist(), 'nu0': sc.nu0.tolist(),
        'rate': 1.0 / dt, 'substeps': sc.substeps, 'mode': 'lockstep', 'duration': duration,
        'current': list(c['v_c']), 'current_sigma': float(c['sigma']),
        'current_time_constant': float(c['time_constant']), 'current_seed': int(c['seed']),
    }
    controller = params_from_config(cfg)
    controller.update({'mode': 'lockstep', 'vehicle_name': sc.vehicle})
    sens = sc.sensing
    if sens != type(sens)():    # the scenario's sensors and acceleration source (else defaults)
        plant.update({'imu_noise': sens.imu_noise, 'noise_std': list(sens.noise_std),
                      'noise_seed': sens.noise_seed})
        controller.update({'accel_source': sens.accel_source,
                           'accel_filter_bandwidth': sens.bandwidth,
                           'accel_filter_damping': sens.damping})
        if sens.accel_source == 'imu':
            plant['wait_for_imu_subscribers'] = 1
    shipped = sc.path and os.path.dirname(os.path.abspath(sc.path)) == scenario_dir()
    ref = sc.name if shipped or not sc.path else sc.path
    trajectory = {'scenario': ref, 'mode': 'lockstep'}
    if sc.extra.get('disturbances'):
        plant['disturbances'] = ref
    return {'plant': plant, 'controller': controller, 'trajectory': trajectory}


def _waits(params: Dict, plant: int, clock: int, trajectory: int, controller: int,
           telemetry: int, recorder: bool) -> Dict:
    """Set how many subscribers each node waits for before the first step."""
    params['plant'].update(wait_for_subscribers=plant, wait_for_clock_subscribers=clock,
                           wait_for_controller=True, wait_for_trajectory=True,
                           wait_for_recorder=recorder)
    params['trajectory']['wait_for_subscribers'] = trajectory
    params['controller'].update(wait_for_subscribers=controller,
                                wait_for_telemetry_subscribers=telemetry)
    return params


def params_file_text(sc: Scenario, kind: Optional[str] = None, dt: Optional[float] = None,
                     duration: Optional[float] = None) -> str:
    """Return a ROS 2 params file (``node: ros__parameters: ...``) for a scenario."""
    import yaml
    params = _waits(node_parameters(sc, kind, dt, duration), 1, 1, 2, 2, 1, True)
    params['plant']['start_delay'] = 1.0
    # The bag is on the header stamps: the recorder needs no node clock (no /clock in a
    # TimeSource of its own, one callback less per step).
    params['recorder'] = {'bag_path': f'bags/{sc.name}', 'stamp_source': 'header'}
    doc = {name: {'ros__parameters': vals} for name, vals in params.items()}
    head = (f'# ROS 2 params file for scenario {sc.name!r}.\n'
            '# Written by: auv-nn params --scenario ' + sc.name + '\n'
            '# Use: ros2 run auv_nn_control <node> --ros-args --params-file <this file>\n')
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=99)


class LockstepRun:
    """
    The nodes of the loop in one process, for the demo, benchmarks and tests.

    ``kind``, ``dt``, ``duration`` override the scenario's; ``bag`` None records nothing;
    ``executor`` is ``events`` or ``single``; ``extra`` holds parameter values per node name;
    ``views`` also runs the views node (recorded under ``views/``); ``in_process`` False
    records every topic over DDS, as separate processes would (the same bag, slower).
    """

    def __init__(self, scenario: Scenario, kind: Optional[str] = None,
                 dt: Optional[float] = None, duration: Optional[float] = None,
                 bag: Optional[str] = None, executor: str = 'events',
                 extra: Optional[Dict[str, Dict]] = None, views: bool = False,
                 in_process: bool = True):
        import rclpy
        from auv_nn_control.ros.controller_node import ControllerNode
        from auv_nn_control.ros.trajectory_node import TrajectoryNode
        from auv_nn_control.ros.common import make_executor
        from auv_nn_control.ros.plant_node import PlantNode
        self.scenario = scenario
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        n_views = int(views)
        # In process, the recorder takes the loop's topics and the telemetry at their
        # publishers (`IN_PROCESS`): the plant, trajectory node and controller wait for each
        # other and the views only.  Over DDS, each waits for the recorder's subscriptions too.
        n_dds = int(bag is not None and not in_process)
        params = _waits(node_parameters(scenario, kind, dt, duration), 1 + n_dds + n_views,
                        1 + n_dds, 1 + n_dds, 1 + n_dds + n_views, n_dds, bool(n_dds))
        params['plant']['compiled'] = True      # the loop runs at the cost of its steps
        for name, vals in (extra or {}).items():
            params.setdefault(name, {}).update(vals)
        self.nodes = []
        try:
            self.recorder = None
            if bag is not None:
                from auv_nn_control.ros.recorder_node import RecorderNode
                rec = {'bag_path': bag, 'stamp_source': 'header'}
                if views:
                    from auv_nn_control.ros.interfaces import RECORDED_TOPICS, VIEWS_PATTERN
                    rec['topics'] = list(RECORDED_TOPICS) + [VIEWS_PATTERN]
                rec.update(params.get('recorder', {}))
                self.recorder = self._node(RecorderNode, rec)
                self.nodes.append(self.recorder)
            self.controller = self._node(ControllerNode, params['controller'])
            self.trajectory = self._node(TrajectoryNode, params['trajectory'])
            self.plant = self._node(PlantNode, params['plant'])
            self.nodes += [self.controller, self.trajectory, self.plant]
            self.views = None
            if views:
                from auv_nn_control.ros.views_node import ViewsNode
                c = params['controller']
                vals = dict({'vehicle': scenario.vehicle, 'mass': c['mass'],
                             'inertia': c['inertia']}, **params.get('views', {}))
                self.views = self._node(ViewsNode, vals)
                self.nodes.insert(-1, self.views)
            if self.recorder is not None and in_process:
                from auv_nn_control.ros.interfaces import TELEMETRY
                taken = IN_PROCESS + tuple('/' + t.name for t in TELEMETRY)
                self.recorder.record_in_process(
                    pub for n in self.nodes for pub in n.publishers if pub.topic_name in taken)
            self.executor = make_executor(self.context, executor)
            for n in self.nodes:
                self.executor.add_node(n)
        except BaseException:
            self.close()
            raise
        self.wall_time = float('nan')

    def _node(self, cls, values: Dict):
        from rclpy.parameter import Parameter
        return cls(context=self.context,
                   parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])

    def add_node(self, node) -> None:
        """Add a node of this run's context (a probe in a test) to the executor."""
        self.nodes.insert(0, node)
        self.executor.add_node(node)

    def spin(self, timeout: float = 3600.0, progress=None) -> bool:
        """Spin until the plant finishes or ``timeout`` wall seconds pass; True if finished."""
        from rclpy.executors import ExternalShutdownException
        t0 = time.perf_counter()
        deadline = t0 + timeout
        plant, spin_once = self.plant, self.executor.spin_once
        n = max(1, plant.n_steps)
        # One spin_once per event, as the bare loop of the bench; the context, the deadline
        # and the progress are looked at every _EVENTS events (a step is about ten).  SIGINT
        # shuts the context down (rclpy's handler): stop then, with what ran.
        try:
            while not plant.done and self.context.ok() and time.perf_counter() < deadline:
                for _ in range(_EVENTS):
                    spin_once(timeout_sec=0.1)
                    if plant.done:
                        break
                if progress is not None:
                    progress(plant.k / n)
        except ExternalShutdownException:
            pass
        self.wall_time = time.perf_counter() - t0
        # Let the last step's wrench and telemetry reach the recorder.
        end = time.perf_counter() + 0.2
        while time.perf_counter() < end and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)
        return self.plant.done

    def close(self) -> None:
        """Close the bag, destroy the nodes and shut the context down (in that order)."""
        import rclpy
        rec = getattr(self, 'recorder', None)
        if rec is not None:
            rec.close_bag()
        ex = getattr(self, 'executor', None)
        if ex is not None:
            ex.shutdown()
        for n in getattr(self, 'nodes', []):
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)


class RunError(ValueError):
    """A node of the loop refused its parameters; the message names the parameter."""


def start_run(scenario: Scenario, **kwargs) -> LockstepRun:
    """Build a `LockstepRun`; a parameter a node refuses becomes a one-line `RunError`."""
    from rclpy.exceptions import ParameterException
    try:
        return LockstepRun(scenario, **kwargs)
    except ParameterException as exc:
        raise RunError('node parameters: ' + ' '.join(str(exc).split())) from None


def run_lockstep(scenario: Scenario, **kwargs) -> LockstepRun:
    """Run a scenario over ROS lock-step to the end and return the closed run object."""
    progress = kwargs.pop('progress', None)
    timeout = kwargs.pop('timeout', 3600.0)
    run = start_run(scenario, **kwargs)
    try:
        finished = run.spin(timeout=timeout, progress=progress)
        if not run.context.ok():
            raise KeyboardInterrupt
        if not finished:
            raise RuntimeError(f'lock-step run did not finish within {timeout:g} s '
                               f'(step {run.plant.k} of {run.plant.n_steps})')
    finally:
        run.close()
    return run


def _six(a, b) -> list:
    return [a.x, a.y, a.z, b.x, b.y, b.z]


def summarise_bag(bag: str) -> dict:
    """Compute the demo summary from a recorded bag: RMS error, peak wrench, weight norm."""
    from auv_nn_control.bags.recording import read_bag
    from auv_nn_control.ros.interfaces import CTRL_ERROR, CTRL_WEIGHTS, WEIGHTS_LAYOUT, WRENCH
    names = ['/' + t.name for t in (CTRL_ERROR, WRENCH, CTRL_WEIGHTS)]
    msgs = read_bag(bag, names)
    e = np.array([_six(m.twist.linear, m.twist.angular) for _, m in msgs[names[0]]])
    tau = np.array([_six(m.wrench.force, m.wrench.torque) for _, m in msgs[names[1]]])
    w = np.array([list(m.data) for _, m in msgs[names[2]]])
    norms = slice(WEIGHTS_LAYOUT.index('w_norm_0'), WEIGHTS_LAYOUT.index('w_norm_5') + 1)
    return {
        'steps': len(e), 'rms': np.sqrt(np.mean(e * e, axis=0)).tolist(),
        'tau_peak': np.max(np.abs(tau), axis=0).tolist(),
        'weight_norms_final': w[-1, norms].tolist() if len(w) else [0.0] * 6,
    }


def check_vehicle(sc: Scenario) -> None:
    """Read and validate the scenario's vehicle file (a ConfigError names the file and key)."""
    from auv_sim.vehicle import load_vehicle
    load_vehicle(sc.vehicle)


def cmd_demo(args) -> int:
    """Run the demo and print its summary."""
    from auv_nn_control.cli import CliError, progress_bar
    from auv_nn_control.outputs import prepare_bag_dir
    from auv_sim.kinematics import DOF_NAMES, WRENCH_NAMES
    sc = load_scenario(args.scenario)
    check_vehicle(sc)
    duration = args.duration if args.duration else sc.duration
    dt = args.dt if args.dt is not None else sc.dt
    if dt > duration:
        raise CliError(f'--dt: the control period {dt:g} s must not exceed the duration '
                       f'{duration:g} s')
    bag = args.bag or os.path.join(args.out, f'{sc.name}_{args.controller or sc.controller.kind}')
    # Only now, with every argument valid.  A bag path the user named is replaced only with
    # --overwrite; the default one under --out is the demo's own and is replaced on a rerun.
    # Either way only a bag this package wrote is removed, anything else is refused.
    prepare_bag_dir(bag, overwrite=args.overwrite or not args.bag,
                    what='--bag' if args.bag else '--out')
    run = run_lockstep(sc, kind=args.controller, dt=args.dt, duration=duration, bag=bag,
                       executor=args.executor, views=True,
                       progress=None if args.quiet else progress_bar('demo (ROS lock-step)'))
    steps = run.plant.k
    s = summarise_bag(bag)
    W = getattr(run.controller.controller, 'W', None)
    w_norm = float(np.linalg.norm(W)) if W is not None else 0.0
    print(f'demo: scenario {sc.name}, law {run.controller.controller.kind}, vehicle '
          f'{sc.vehicle}, dt {run.plant.dt * 1e3:g} ms, {duration:g} s simulated')
    print('  RMS error : ' + ', '.join(f'{n} {v:.4g}' for n, v in zip(DOF_NAMES, s['rms'])))
    print('  peak |tau|: ' + ', '.join(f'{n} {v:.4g}' for n, v in zip(
        WRENCH_NAMES, s['tau_peak'])))
    print(f'  ||W_hat||_F final: {w_norm:.4g}')
    print(f'  wall time {run.wall_time:.2f} s, {steps / run.wall_time:.0f} steps/s '
          f'({steps} steps, {run.controller.counts["steps"]} controller steps)')
    print(f'  bag: {bag}')
    return 0 if math.isfinite(w_norm) else 1


def cmd_params(args) -> int:
    """Print or write the ROS 2 params file of a scenario (its vehicle file is checked)."""
    sc = load_scenario(args.scenario)
    check_vehicle(sc)
    text = params_file_text(sc, args.controller)
    if args.out:
        from auv_nn_control.outputs import OutputDir
        out = OutputDir(os.path.dirname(args.out) or '.', overwrite=args.overwrite)
        with open(out.claim(os.path.basename(args.out)), 'w', encoding='utf-8') as f:
            f.write(text)
        out.done()
        print(f'wrote {args.out}')
    else:
        print(text, end='')
    return 0


def register_cli(sub) -> None:
    """Add the ``demo`` and ``params`` sub-commands to ``auv-nn``."""
    from auv_nn_control.cli import file_arguments, non_negative, positive
    pp = sub.add_parser('params', help='write the ROS 2 params file of a scenario')
    pp.add_argument('--scenario', default='paper', help='shipped name or path')
    pp.add_argument('--controller', choices=('lpnn', 'smc', 'pd'), help='override the law')
    file_arguments(pp, what='file to write (default: stdout)')
    pp.set_defaults(func=cmd_params)
    d = sub.add_parser('demo', help='run the ROS 2 closed loop in one process (lock-step)')
    d.add_argument('--scenario', default='paper', help='shipped name or path')
    d.add_argument('--controller', choices=('lpnn', 'smc', 'pd'), help='override the law')
    d.add_argument('--dt', type=positive, help='override the control period, s (> 0)')
    d.add_argument('--duration', type=non_negative, default=20.0,
                   help='simulated seconds (default 20; 0 = the scenario duration)')
    d.add_argument('--bag', help='bag directory (default: OUT/<scenario>_<law>, replaced on a '
                   'rerun); a --bag that exists is refused unless --overwrite')
    d.add_argument('--overwrite', action='store_true',
                   help='replace an existing bag written by this package')
    d.add_argument('--out', default='out/demo', help='output directory')
    d.add_argument('--executor', choices=('events', 'single'), default='events')
    d.add_argument('--quiet', action='store_true', help='no progress bar')
    d.set_defaults(func=cmd_demo)
