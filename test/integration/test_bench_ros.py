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
Smoke tests of the ROS rows of ``auv-nn bench``, each row function in a very short mode.

Only the shape of the rows is checked (value, anchor and ratio present, finite, positive) and
generous sanity bounds: the machine is shared, so no timing goal is asserted.
"""

import math

from auv_nn_control.bench import numeric as bench
from auv_nn_control.bench import ros as bench_ros
from auv_nn_control.bench import rows as bench_rows
import pytest


def _check(rows, n, low, high):
    assert len(rows) == n
    for r in rows:
        for key in ('value', 'anchor', 'ratio'):
            v = r[key]
            assert isinstance(v, float) and math.isfinite(v) and v > 0.0, (r['row'], key, v)
        assert low <= r['value'] <= high, (r['row'], r['value'])
        assert r['values']['min'] <= r['values']['max']
    assert bench_rows.format_rows(rows).count('\n') == n + 1


def test_row_functions_registered():
    """Bench picks up the four ROS row functions after its own."""
    funcs = bench.row_functions()
    assert funcs[-4:] == bench_ros.ROW_FUNCTIONS
    assert [f.__name__ for f in bench_ros.ROW_FUNCTIONS] == [
        'bench_lockstep', 'bench_latency', 'bench_recorder', 'bench_memory']


def test_lockstep_row():
    """The one-process loop and the bare loop both run and give steps/s."""
    rows = bench_ros.bench_lockstep(True, repeats=1, duration=0.4)
    _check(rows, 1, 10.0, 1e6)
    assert rows[0]['unit'] == 'steps/s'
    # /clock, odom, accel, trajectory and wrench at every step, the 7 telemetry topics at
    # 100 Hz of the 1 kHz loop (and a few /diagnostics).
    assert rows[0]['messages_per_step'] == pytest.approx(5.7, abs=0.2)


def test_latency_rows():
    """The controller node and the echo anchor answer the probe at both rates."""
    rows = bench_ros.bench_latency(True, blocks=1, seconds=0.4)
    _check(rows, 6, 1.0, 1e6)   # us: above 1 us, below one second
    for rate in ('100', '1000'):
        p50, p99 = (next(r for r in rows if r['row'].endswith(f' {rate} Hz, {q}'))
                    for q in ('p50', 'p99'))
        assert p50['goal'] == '<= 1.5x echo'
        assert p50['met'] is (p50['value'] <= 1.5 * p50['anchor'])
        assert p99['goal'] == '<= echo + 300'
        assert p99['met'] is (p99['value'] <= p99['anchor'] + 300.0)
    assert all(r['samples'] >= 20 for r in rows)


def test_recorder_row():
    """The recorder writes every message published to it; the BagWriter anchor runs."""
    rows = bench_ros.bench_recorder(True, repeats=1, steps=200)
    _check(rows, 1, 100.0, 1e8)
    assert rows[0]['lossless'] is True
    assert rows[0]['messages'] == 200 * 12


def test_memory_rows():
    """Peak RSS of a short demo and of a lock-step run at two lengths, with and without bag."""
    rows = bench_ros.bench_memory(True, demo_duration=1.0, lengths=(1.0, 3.0))
    _check(rows, 3, 10.0, 4096.0)   # MiB
    assert rows[2]['bag_mib'] > 0.0
    assert all(math.isfinite(r['growth_mib_per_sim_min']) for r in rows[1:])


def test_ablation_runs_every_variant_against_the_bare_loop(monkeypatch):
    """Each variant runs once per repeat with its recorder flag and parameters."""
    from auv_nn_control.bench.ros import loop
    calls = []

    def fake_loop(duration, record=True, extra=None):
        calls.append((record, extra))
        return {'steps_per_s': 100.0 if record else 200.0, 'messages_per_step': 12.0 * record}

    monkeypatch.setattr(loop, 'bare_loop_rate', lambda steps: 400.0)
    monkeypatch.setattr(loop, 'lockstep_loop_rate', fake_loop)
    rows = loop.ablation(repeats=2, duration=0.3)
    assert calls == list(loop.VARIANTS.values()) * 2
    assert [r['ratio'] for r in rows] == [0.25 if rec else 0.5
                                          for rec, _ in loop.VARIANTS.values()]
    assert rows[1]['messages_per_step'] == 0.0
