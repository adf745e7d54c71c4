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
The loop as separate processes, started from the installed executables with a params file.

This is what a user does with ``ros2 run auv_nn_control <node> --ros-args --params-file ...``;
here the console scripts of the pip-installed package are run directly (no ros2 CLI).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from auv_nn_control.recording import read_bag
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
PARAMS = ROOT / 'config' / 'params' / 'paper.yaml'


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, wait, and SIGKILL only at the end."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait()
    return proc.returncode


@pytest.mark.parametrize('exe', ['plant_node', 'controller_node', 'trajectory_node',
                                 'recorder_node', 'replay_node', 'auv-nn'])
def test_console_scripts_installed(exe):
    """Every executable of setup.py is installed next to the interpreter."""
    assert (BIN / exe).exists(), f'{exe} missing in {BIN}: pip install -e . first'


def test_separate_process_loop_runs_and_records(tmp_path, ros_env):
    """Four processes close the lock-step loop over DDS and the recorder keeps every step."""
    bag = tmp_path / 'bag'
    duration, rate = 1.0, 1000
    steps = int(duration * rate)
    common = ['--ros-args', '--params-file', str(PARAMS)]
    log = {}
    procs = {}

    def start(name, *extra):
        log[name] = open(tmp_path / f'{name}.log', 'w')
        procs[name] = subprocess.Popen([str(BIN / name), *common, *extra], env=ros_env,
                                       stdout=log[name], stderr=subprocess.STDOUT)

    try:
        start('recorder_node', '-p', f'bag_path:={bag}')
        start('controller_node')
        start('trajectory_node')
        start('plant_node', '-p', f'duration:={duration}', '-p', 'wait_for_subscribers:=2',
              '-p', 'wait_for_clock_subscribers:=2', '-p', 'wait_for_wrench_subscribers:=2',
              '-p', 'start_delay:=1.0')
        try:
            rc = procs['plant_node'].wait(timeout=120)
        except subprocess.TimeoutExpired:
            rc = None
        time.sleep(1.0)
        codes = {n: _stop(p) for n, p in procs.items() if n != 'plant_node'}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in log.values():
            f.close()
    logs = {n: (tmp_path / f'{n}.log').read_text() for n in log}
    assert rc == 0, f'plant exit {rc}:\n{logs["plant_node"]}'
    assert all(c == 0 for c in codes.values()), f'exit codes {codes}\n{logs}'
    assert (bag / 'metadata.yaml').exists(), logs['recorder_node']
    msgs = read_bag(bag, ['/wrench', '/odom', '/accel', '/trajectory', '/clock'])
    # The plant publishes steps 0..n-1 and stops after the n-th wrench.
    assert len(msgs['/odom']) == steps, logs['plant_node']
    assert len(msgs['/accel']) == steps
    assert len(msgs['/clock']) == steps
    assert len(msgs['/trajectory']) == steps
    # One wrench per step; after the plant stops, the controller's watchdog may add one zero
    # wrench restamped with the last step.
    wrenches = msgs['/wrench']
    assert steps <= len(wrenches) <= steps + 1
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in wrenches]
    assert stamps[:steps] == [k * 10**6 for k in range(steps)]
    for _, m in wrenches[steps:]:
        assert (m.wrench.force.x, m.wrench.torque.y) == (0.0, 0.0)
    assert 'lock-step timeouts' not in logs['plant_node']
    assert os.path.getsize(next(bag.glob('*.mcap'))) > 0
