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
Batched plant rows of ``auv-nn bench``, on one thread and on all, and the machine's peak.

The batch is `auv_sim.model.derivative` stepped by `auv_sim.integrators.rk4`, compiled and
looped over N vehicles by `auv_sim.fast.rk4_rows` (the code `BatchPlant` runs), on numba's
threads (all cores) and on one thread (the per-core figure).  The vehicles differ (the
shipped REMUS 100 sets with masses spread by 10 %).  The anchor is the independent
matrix-form reference, `auv_sim.vehicle.dynamics` stepped by `auv_sim.integrators.rk4_step`,
one vehicle at a time.  At N = 1000 the same batch is also split into one chunk per core,
each chunk stepped on one thread in its own process from a common start time (the row value
is all vehicle-steps over the span from the first start to the last end).  The batched
closed loop (`auv_nn_control.sim.simulation.run_batch`: `BatchPlant`, `BatchController` lpnn
with adaptation, `closed_loop`) is timed at N = 1000 against the single-vehicle `run`.

`bench_peak` measures what bounds that: numpy's matmul (BLAS) rate and the arithmetic of one
vehicle's RK4 step, counted by running the derivative on floats that count their operations
(`count_ops`); a compiled kernel at the matmul peak (each operation one flop, sin/cos 20
flops) is the limit of one core.
"""

import collections
from concurrent.futures import ProcessPoolExecutor
import math
import multiprocessing
import os
import statistics
import time
from typing import Dict, List, Optional
from unittest import mock

from auv_nn_control.bench.rows import rate, row
from auv_sim import model
from auv_sim.batch import VehicleBatch
from auv_sim.integrators import rk4_step
from auv_sim.model import Coefficients, derivative, packed, restoring_coefficients
from auv_sim.vehicle import dynamics, load_vehicle
import numpy as np

__all__ = ['bench_batch', 'bench_peak', 'closed_loop_row', 'cores', 'count_ops', 'parallel_row']

X0 = (0.0, 0.0, 0.0, 0.05, 0.1, 0.2, 2.5, 0.1, 0.05, 0.01, 0.02, 0.03)
TAU = (20.0, 0.0, 0.0, 0.0, 2.0, 1.0)
#: RK4 steps per repeat in quick mode, per N (4x in a full run).
CALLS = {1: 500, 100: 50, 1000: 20}
#: Operations per RK4 step outside the four derivatives: three ``x + a k`` (2 each),
#: ``k1 + 2 k2 + 2 k3 + k4`` (5) and the last ``x + h/6 k`` (2), on the 12 components.
RK4_OPS = 12 * (3 * 2 + 5 + 2)
TRIG_FLOPS = 20


def batch_inputs(first: int, n: int, total: int):
    """Return (packed models, states, wrenches, g) of vehicles first..first+n-1 of ``total``."""
    base = [load_vehicle(name) for name in ('remus100_prestero', 'remus100_prestero_neutral')]
    vs = [base[i % 2].replace(mass=base[i % 2].mass * (1.0 + 0.1 * i / total))
          for i in range(first, first + n)]
    b = VehicleBatch.from_vehicles(vs)
    return (packed(b), np.repeat(np.array(X0)[:, None], n, axis=1),
            np.repeat(np.array(TAU)[:, None], n, axis=1),
            np.array(restoring_coefficients(b.W, b.B, b.r_G, b.r_B)))


def _batch_rate(K, xs, F, g, calls: int, n_threads: Optional[int] = None) -> float:
    """Return RK4 steps/s of one batch (times N: vehicle-steps/s) on ``n_threads``."""
    from auv_sim.fast import rk4_rows, threads
    with threads(n_threads):
        rk4_rows(0.0, K, xs, F, g, None, 0.001, 1)  # compiled or loaded from the cache
        return rate(lambda: rk4_rows(0.0, K, xs, F, g, None, 0.001, 1), calls)


_CHUNKS: Dict[tuple, tuple] = {}


def _chunk_run(first: int, n: int, total: int, calls: int, start_at: float) -> tuple:
    """Worker: step one chunk ``calls`` times from ``start_at``; return (t0, t1, CPU s)."""
    key = (first, n, total)
    if key not in _CHUNKS:
        _CHUNKS[key] = batch_inputs(first, n, total)
    inputs = _CHUNKS[key]
    while time.monotonic() < start_at:
        time.sleep(0.001)
    t0, c0 = time.monotonic(), time.process_time()
    _batch_rate(*inputs, calls, n_threads=1)
    return t0, time.monotonic(), time.process_time() - c0


def cores() -> int:
    """Return the number of cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count()


def _parallel_rate(pool, total: int, workers: int, calls: int, warm: bool = False) -> tuple:
    """Return (vehicle-steps/s, per CPU-second) of ``total`` vehicles over ``workers``."""
    bounds = np.linspace(0, total, workers + 1).round().astype(int)
    start_at = time.monotonic() + (5.0 if warm else 0.05)
    futs = [pool.submit(_chunk_run, int(a), int(b - a), total, calls, start_at)
            for a, b in zip(bounds[:-1], bounds[1:])]
    spans = [f.result() for f in futs]
    steps = total * calls
    return (steps / (max(s[1] for s in spans) - min(s[0] for s in spans)),
            steps / sum(s[2] for s in spans))


def parallel_row(quick: bool, repeats: int, total: int = 1000) -> dict:
    """N = ``total`` split over one process per core (one thread each), against one process."""
    workers = cores()
    calls = CALLS.get(total, 20) * (2 if quick else 8)
    single = batch_inputs(0, total, total)
    vals, anch, cpu, anch_cpu = [], [], [], []
    ctx = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        _parallel_rate(pool, total, workers, 1, warm=True)
        for _ in range(repeats):
            c0 = time.process_time()
            anch.append(total * _batch_rate(*single, calls))
            anch_cpu.append(total * calls / (time.process_time() - c0))
            wall, per_cpu = _parallel_rate(pool, total, workers, calls)
            vals.append(wall)
            cpu.append(per_cpu)
    value = statistics.median(vals)
    return row(f'batched plant RK4 step, N = {total}, {workers} processes x 1 thread',
               'vehicle-steps/s', vals, anch, per_core=value / workers,
               per_cpu_second=statistics.median(cpu),
               anchor_per_cpu_second=statistics.median(anch_cpu),
               anchor_note=f'N = {total} in one process, on all its threads')


def bench_batch(quick: bool = False) -> List[dict]:
    """Return the batched RK4 step at N = 1, 100, 1000 (all threads, and one), vehicle-steps/s."""
    v = load_vehicle('remus100_prestero')
    params = {'vehicle': v}
    x0, tau = np.array(X0), np.array(TAU)
    repeats = 3 if quick else 5
    rows = []
    for n, n_threads in ((1, None), (100, None), (1000, None), (1000, 1)):
        batch = batch_inputs(0, n, n)
        calls = CALLS[n] * (10 if quick else 40)
        vals, anch = [], []
        for _ in range(repeats):
            anch.append(rate(lambda: rk4_step(dynamics, 0.0, x0, tau, params, 0.001), 300))
            vals.append(n * _batch_rate(*batch, calls, n_threads))
        label = f'{n_threads} thread' if n_threads else f'{threading_cores()} threads'
        goal = {'goal': '>= 2000000', 'met': statistics.median(vals) >= 2e6} if (
            n == 1000 and n_threads is None) else {}
        rows.append(row(f'batched plant RK4 step, N = {n}, {label}', 'vehicle-steps/s', vals,
                        anch, anchor_note='matrix-form reference (vehicle.dynamics, rk4_step), '
                        'one vehicle', **goal))
    return rows + [parallel_row(quick, repeats), closed_loop_row(quick, repeats)]


def threading_cores() -> int:
    """Return the threads the batch runs on by default (numba's)."""
    import numba
    return numba.get_num_threads()


def closed_loop_row(quick: bool, repeats: int, n: int = 1000) -> dict:
    """Return `simulation.run_batch` (lpnn, N runs) against `simulation.run`, vehicle-steps/s."""
    from auv_nn_control.sim.scenario import load_scenario
    from auv_nn_control.sim.simulation import run, run_batch
    sc = load_scenario('paper')
    v = load_vehicle(sc.vehicle)
    vs = [v.replace(mass=v.mass * (1.0 + 0.1 * i / n)) for i in range(n)]
    cfg = sc.controller.with_changes(kind='lpnn')
    lengths = {'batch': (0.01, 0.04) if quick else (0.02, 0.12),
               'one': (0.05, 0.3) if quick else (0.1, 1.0)}

    def extra(fn, which: str) -> tuple:
        """Return the steps of the longer run beyond the shorter (no set-up), wall and CPU s."""
        short, long_ = lengths[which]
        c0 = time.process_time()
        wall = -fn(short).wall_time
        c1 = time.process_time()
        wall += fn(long_).wall_time
        cpu_s = (time.process_time() - c1) - (c1 - c0)
        return int(round((long_ - short) / sc.dt)), wall, cpu_s

    vals, anch, cpu = [], [], []
    for _ in range(repeats):
        steps, wall, _ = extra(lambda d: run(sc, kind='lpnn', duration=d), 'one')
        anch.append(steps / wall)
        steps, wall, cpu_s = extra(lambda d: run_batch(sc, vs, cfg, duration=d), 'batch')
        vals.append(n * steps / wall)
        cpu.append(n * steps / cpu_s)
    return row(f'batched closed loop run_batch() lpnn, N = {n}, 1 process', 'vehicle-steps/s',
               vals, anch, per_cpu_second=statistics.median(cpu),
               anchor_note='closed loop run() of one vehicle; the steps of a longer run '
               'beyond a shorter one, without the set-up')


class _Counted(float):
    """A float that counts the arithmetic made with it (its results are counted floats)."""

    calls: collections.Counter = collections.Counter()


def _counting(name: str):
    """Return the counted form of the float method ``name`` (``x * y`` and ``y * x``: mul)."""
    op, key = getattr(float, name), name.strip('_')
    key = key[1:] if key in ('radd', 'rsub', 'rmul', 'rtruediv') else key

    def counted(self, *other):
        _Counted.calls[key] += 1
        return _Counted(op(self, *other))
    return counted


for _name in ('__add__', '__radd__', '__sub__', '__rsub__', '__mul__', '__rmul__',
              '__truediv__', '__rtruediv__', '__neg__', '__abs__'):
    setattr(_Counted, _name, _counting(_name))


class _CountingMath:
    """The ``math`` functions the model calls, counting sin and cos."""

    nan = float('nan')

    @staticmethod
    def sin(a):
        _Counted.calls['sin'] += 1
        return _Counted(math.sin(a))

    @staticmethod
    def cos(a):
        _Counted.calls['cos'] += 1
        return _Counted(math.cos(a))


def count_ops(n: int = 1) -> Dict[str, int]:
    """Return the operations of one vehicle's derivative, by name (``n`` ignored: per vehicle)."""
    coef = Coefficients(load_vehicle('remus100_prestero'))
    _Counted.calls = collections.Counter()
    with mock.patch.object(model, 'math', _CountingMath):
        derivative(0.0, [_Counted(a) for a in X0], coef, [_Counted(a) for a in TAU],
                   coef.g_nominal)
    return dict(_Counted.calls)


def _best(fn, calls: int, repeats: int) -> float:
    """Return the shortest time of one call, s, over ``repeats`` runs of ``calls`` calls."""
    return min(1.0 / rate(fn, calls) for _ in range(repeats))


def bench_peak(quick: bool = False) -> List[dict]:
    """Return the machine's numpy peak and the per-core limit of the batched step."""
    repeats = 3 if quick else 5
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((2, 1000, 1000))
    a, b = rng.standard_normal((2, 1000))
    big = rng.standard_normal((2, 100_000))
    workers = cores()
    matmul = 2e9 / _best(lambda: A @ B, 3, repeats) / 1e9          # GFLOP/s, all cores
    t_mul = _best(lambda: a * b, 2000, repeats)                     # s per call, N = 1000
    t_sin = _best(lambda: np.sin(a), 2000, repeats)
    t_big = _best(lambda: big[0] * big[1], 20, repeats)
    ops = count_ops()
    trig = ops.get('sin', 0) + ops.get('cos', 0)
    arith = sum(ops.values()) - trig
    flops = 4 * arith + RK4_OPS + 4 * trig * TRIG_FLOPS
    per_core = matmul / workers
    extra = {'calls_per_derivative': ops, 'elementwise_n1000_gflops': 1e3 / t_mul / 1e9,
             'elementwise_n100000_gflops': 1e5 / t_big / 1e9, 'sin_n1000_per_s': 1e3 / t_sin,
             'matmul_all_cores_gflops': matmul, 'flops_per_vehicle_step': flops}
    return [
        row('numpy matmul 1000 x 1000 (BLAS), per core', 'GFLOP/s', [per_core], **extra),
        row('limit: batched RK4 step, one core, compiled at the matmul peak',
            'vehicle-steps/s', [per_core * 1e9 / flops], flops_per_vehicle_step=flops),
    ]
