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
Speed measurements of the numpy core, each against an anchor measured in the same run.

``auv-nn bench [--quick] [--json FILE]`` prints one table row per measurement (row, value,
unit, anchor, ratio, goal, met) and writes every repeat's min/median/max to JSON.  The
anchors (`auv_nn_control.bench.anchors`) are plain numpy implementations of the same
computation:

- plant: `auv_sim.vehicle.dynamics` + `auv_sim.integrators.rk4_step` (matrices built each
  call), against `auv_sim.model.derivative` compiled (`auv_sim.fast`) and as plain Python,
  and `auv_sim.simulator.Plant`;
- controllers: `AnchorController`, the law written with 6x6 ``J``/``J_dot`` matrices,
  ``np.linalg.solve`` and ``np.outer``;
- closed loop: the sequence of `auv_nn_control.sim.simulation.run` with both anchors;
- batch and the machine's peak: `auv_nn_control.bench.batch`.

Timings are wall-clock on a possibly shared machine: the value is the median over repeats,
anchor and subject alternate within each repeat so both see the same load.  Rows are made
by the functions in `ROW_FUNCTIONS` (``f(quick) -> list of rows``, built with
`auv_nn_control.bench.rows.row`); the ROS 2 rows come from the optional package named by
`ROS_ROWS_MODULE`, imported only when ``bench`` runs, whose own ``ROW_FUNCTIONS`` are
appended.  Without it (or without rclpy) the ROS rows are simply absent.
"""

import argparse
import importlib
import json
import os
import resource
import statistics
import sys
import time
from typing import Callable, List, Optional

from auv_nn_control.bench.anchors import anchor_loop, AnchorController
from auv_nn_control.bench.batch import bench_batch, bench_peak, TAU, X0
from auv_nn_control.bench.rows import format_rows, rate, row
from auv_nn_control.core.adaptation import AdaptationConfig
from auv_nn_control.core.controllers import desired_to_body, make_controller
from auv_nn_control.sim.scenario import load_scenario
from auv_nn_control.sim.simulation import build_plant, run
from auv_sim.integrators import rk4, rk4_step
from auv_sim.model import Coefficients, derivative
from auv_sim.simulator import Plant
from auv_sim.vehicle import dynamics, load_vehicle
import numpy as np

__all__ = ['ROW_FUNCTIONS', 'ROS_ROWS_MODULE', 'bench_closed_loop', 'bench_controllers',
           'bench_plant', 'cmd_bench', 'register_cli', 'row_functions', 'run_bench']

#: The optional module with the ROS 2 rows (lock-step loop, latency, recorder, memory).
ROS_ROWS_MODULE = 'auv_nn_control.bench.ros'
SCENARIO = 'paper'


def _inputs():
    sc = load_scenario(SCENARIO)
    plant = build_plant(sc)
    plant.step(np.array([50.0, 0.0, 0.0, 0.0, 5.0, 5.0]), 0.01)
    eta_d, q_dot_d, q_ddot_d = sc.trajectory().sample(0.3)
    nu_d, nu_dot_d = desired_to_body(eta_d, q_dot_d, q_ddot_d)
    return sc, (plant.x[:6].copy(), plant.x[6:].copy(), plant.nu_dot.copy(), eta_d, nu_d,
                nu_dot_d)


def bench_controllers(quick: bool = False) -> List[dict]:
    """Return one row per law (lpnn with adaptation, smc, pd), us/step, against the anchor."""
    sc, args = _inputs()
    repeats, n = (3, 2000) if quick else (5, 5000)
    rows = []
    for kind in ('lpnn', 'smc', 'pd'):
        cfg = sc.controller.with_changes(kind=kind, adaptation=AdaptationConfig())
        fast, anchor = make_controller(cfg), AnchorController(cfg)
        vals, anch = [], []
        for _ in range(repeats):
            anch.append(1e6 / rate(lambda: anchor.update(0.001, *args), n))
            vals.append(1e6 / rate(lambda: fast.update(0.001, *args), n))
        label = 'lpnn (with adaptation)' if kind == 'lpnn' else kind
        rows.append(row(f'controller step, {label}', 'us/step', vals, anch,
                        higher_is_better=False))
    return rows


def bench_plant(quick: bool = False) -> List[dict]:
    """Return the single-vehicle RK4 step (goal >= 3x and >= 15,000 steps/s) and Plant.step."""
    from auv_sim.fast import rk4_rows
    v = load_vehicle(load_scenario(SCENARIO).vehicle)
    x0, tau = np.array(X0), np.array(TAU)
    params = {'vehicle': v}
    coef = Coefficients(v)
    x_list, tau_list = list(X0), list(TAU)
    col = (coef.packed[None], x0[:, None], tau[:, None], np.array(coef.g_nominal)[:, None],
           None, 0.001, 1)
    plant = Plant(v, x0[:6], x0[6:])
    repeats, n = (3, 3000) if quick else (5, 10000)
    anch, vals, py, pl = [], [], [], []
    for _ in range(repeats):
        anch.append(rate(lambda: rk4_step(dynamics, 0.0, x0, tau, params, 0.001), n))
        vals.append(rate(lambda: rk4_rows(0.0, *col, parallel=False), n))
        py.append(rate(lambda: rk4(derivative, 0.0, x_list, 0.001, 1, coef, tau_list,
                                   coef.g_nominal), n))
        plant.reset()
        pl.append(rate(lambda: plant.step(tau, 0.001), n))
    ratio = statistics.median(vals) / statistics.median(anch)
    fast = statistics.median(vals)
    return [
        row('plant RK4 step (model.derivative, compiled)', 'steps/s', vals, anch,
            '>= 3x and >= 15000', ratio >= 3.0 and fast >= 15000.0),
        row('plant RK4 step (the same source as plain Python)', 'steps/s', py, anch),
        row('Plant.step (limits, RK4, nu_dot)', 'steps/s', pl, anch),
    ]


def bench_closed_loop(quick: bool = False) -> List[dict]:
    """Return `simulation.run` (plant + lpnn + trajectory), steps/s; goal >= 10,000."""
    sc = load_scenario(SCENARIO)
    repeats, duration = (3, 1.0) if quick else (5, 2.0)
    steps = int(round(duration / sc.dt))
    vals, anch = [], []
    for _ in range(repeats):
        anch.append(anchor_loop(sc, steps))
        res = run(sc, kind='lpnn', duration=duration)
        vals.append(steps / res.wall_time)
    return [row(f'closed loop run() lpnn, {1.0 / sc.dt:.0f} Hz', 'steps/s', vals, anch,
                '>= 10000', statistics.median(vals) >= 10000.0)]


#: The row-producing functions of the core; each takes ``quick`` and returns rows.
ROW_FUNCTIONS: List[Callable[[bool], List[dict]]] = [
    bench_plant, bench_controllers, bench_closed_loop, bench_batch, bench_peak,
]


def row_functions() -> List[Callable[[bool], List[dict]]]:
    """Return the core row functions, then the ROS 2 ones (imported lazily) when present."""
    funcs = list(ROW_FUNCTIONS)
    try:
        mod = importlib.import_module(ROS_ROWS_MODULE)
    except ImportError:
        return funcs
    return funcs + list(getattr(mod, 'ROW_FUNCTIONS', []))


def run_bench(quick: bool = False, progress: Optional[Callable[[str], None]] = None) -> dict:
    """Run every row function (``progress`` gets each name); return the rows and timings."""
    t0 = time.perf_counter()
    rows, seconds = [], {}
    for fn in row_functions():
        if progress is not None:
            progress(fn.__name__)
        t1, c1 = time.perf_counter(), _cpu()
        rows.extend(fn(quick))
        seconds[fn.__name__] = {'wall': time.perf_counter() - t1, 'cpu': _cpu() - c1}
    return {'quick': quick, 'wall_time': time.perf_counter() - t0, 'seconds': seconds,
            'rows': rows}


def _cpu() -> float:
    """Return the CPU seconds of this process and its finished children."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmarks, print the table and write the JSON file."""
    def progress(name):
        sys.stderr.write(f'bench: {name} ...\n')

    out = None
    if args.json:                       # refused now, not after the benchmarks ran
        from auv_nn_control.outputs import OutputDir
        out = OutputDir(os.path.dirname(args.json) or '.', overwrite=args.overwrite,
                        what='--json')
        out.check([os.path.basename(args.json)])
    result = run_bench(quick=args.quick, progress=progress)
    print(format_rows(result['rows']))
    print(f'({"quick, " if args.quick else ""}{result["wall_time"]:.1f} s; value = median '
          'over repeats, min/median/max in the JSON)')
    if args.json:
        with open(out.claim(os.path.basename(args.json)), 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=2)
        out.done()
        print(f'wrote {args.json}')
    return 0


def register_cli(subparsers) -> None:
    """Add the ``bench`` sub-command to the ``auv-nn`` parser (`cli.build_parser`)."""
    from auv_nn_control.cli import file_arguments
    p = subparsers.add_parser('bench', help='measure the speed of the core against anchors')
    p.add_argument('--quick', action='store_true',
                   help='fewer repeats and shorter runs (under two minutes)')
    file_arguments(p, '--json', what='write every row and repeat to FILE')
    p.set_defaults(func=cmd_bench)
