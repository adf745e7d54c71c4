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
Check the wiring of ``auv-nn bench`` without timing anything long.

The measurements themselves run with ``auv-nn bench --quick`` (about 25 s here).
"""

import json

from auv_nn_control.bench import numeric as bench
from auv_nn_control.bench import rows
from auv_nn_control.cli import build_parser, main
import pytest


def test_bench_is_a_cli_subcommand():
    """Check that the bench sub-command and its options are registered."""
    args = build_parser().parse_args(['bench', '--quick', '--json', 'out.json'])
    assert args.quick and args.json == 'out.json' and args.func is bench.cmd_bench


def test_row_functions_start_with_the_core_rows():
    """Check the hook: core rows first, the optional ROS rows after."""
    funcs = bench.row_functions()
    assert funcs[:len(bench.ROW_FUNCTIONS)] == bench.ROW_FUNCTIONS
    assert bench.ROS_ROWS_MODULE == 'auv_nn_control.bench.ros'


def test_row_ratio_and_table():
    """Check the ratio direction for rates and times, and the table cells."""
    rate = rows.row('r', 'steps/s', [30.0, 20.0, 40.0], [10.0, 10.0], '>= 3x', True)
    time_ = rows.row('t', 'us/step', [5.0], [20.0], higher_is_better=False)
    assert rate['value'] == 30.0 and rate['ratio'] == pytest.approx(3.0)
    assert rate['values'] == {'min': 20.0, 'median': 30.0, 'max': 40.0}
    assert time_['ratio'] == pytest.approx(4.0)
    table = rows.format_rows([rate, time_, rows.row('n', 'x', [1.0], goal='>= 2', met=False)])
    lines = table.splitlines()
    assert lines[0] == '| row | value | unit | anchor | ratio | goal | met |'
    assert '| r | 30 | steps/s | 10 | 3.00x | >= 3x | yes |' in lines
    assert lines[-1].endswith('| >= 2 | NO |')


def test_cli_writes_json(tmp_path, monkeypatch):
    """Check the command prints the table and writes the rows (with a stub row function)."""
    row = rows.row('stub', 'steps/s', [2.0, 1.0, 3.0], [1.0])
    monkeypatch.setattr(bench, 'row_functions', lambda: [lambda quick: [row]])
    out = tmp_path / 'bench.json'
    assert main(['bench', '--quick', '--json', str(out)]) == 0
    data = json.loads(out.read_text(encoding='utf-8'))
    assert data['quick'] is True and data['rows'][0]['values']['max'] == 3.0


def test_batch_split_over_processes_counts_every_vehicle_step():
    """Check the all-cores row: one chunk per core, rates and per-core figure consistent."""
    from auv_nn_control.bench import batch
    r = batch.parallel_row(True, repeats=1, total=40)
    workers = batch.cores()
    assert r['row'].endswith(f'N = 40, {workers} processes x 1 thread')
    assert r['value'] > 0.0 and r['anchor'] > 0.0
    assert r['per_core'] == pytest.approx(r['value'] / workers)
    assert r['per_cpu_second'] > 0.0 and r['anchor_per_cpu_second'] > 0.0


def test_peak_rows_and_counted_step():
    """Check that the counted derivative has the six trig calls and the limit follows."""
    from auv_nn_control.bench import batch
    ops = batch.count_ops()
    assert ops['sin'] == 3 and ops['cos'] == 3 and ops['mul'] > 3 * 36 and ops['add'] > 100
    assert ops['abs'] == 6, 'the quadratic damping: |nu_r| nu_r'
    peak, compiled = batch.bench_peak(True)
    flops = compiled['flops_per_vehicle_step']
    assert flops == peak['flops_per_vehicle_step'] == (
        4 * (sum(ops.values()) - 6) + batch.RK4_OPS + 4 * 6 * batch.TRIG_FLOPS)
    assert compiled['value'] == pytest.approx(peak['value'] * 1e9 / flops)


def test_batched_closed_loop_row_times_the_steps():
    """Check the batched closed-loop row: N runs against one, rates from the extra steps."""
    from auv_nn_control.bench import batch
    r = batch.closed_loop_row(True, repeats=1, n=4)
    assert r['row'].endswith('N = 4, 1 process') and r['unit'] == 'vehicle-steps/s'
    assert r['value'] > 0.0 and r['anchor'] > 0.0 and r['per_cpu_second'] > 0.0
