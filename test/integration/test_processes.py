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

This is what a user does with ``ros2 run auv_nn_control <node> --ros-args --params-file ...``
(the README's recipe); here the console scripts of the pip-installed package are run directly
(no ros2 CLI).  Every process runs in its own session and is stopped with SIGINT to its group.
"""

import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import time

from auv_nn_control.bags.reading import bag_topics, iter_raw
from auv_nn_control.ros.demo import run_lockstep
from auv_nn_control.sim.scenario import load_scenario
from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
PARAMS = ROOT / 'config' / 'params' / 'paper.yaml'
TELEMETRY = ['/controller/u_ff', '/controller/u_pd', '/controller/u_nn', '/controller/tau_cmd',
             '/controller/error', '/controller/s', '/controller/weights']
LOOP_TOPICS = ['/clock', '/odom', '/accel', '/trajectory', '/wrench', *TELEMETRY]
DURATION = 0.5      # simulated seconds of each four-process run (500 steps at 1 kHz)
STEPS = 500
RUNS = 6


def _start(argv, env, log_path) -> subprocess.Popen:
    """Start a process in its own session, output to a log file."""
    with open(log_path, 'w') as log:
        return subprocess.Popen([str(a) for a in argv], env=env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen, timeout: float = 15.0, signalled: bool = False) -> int:
    """SIGINT to the process group (unless ``signalled``), wait, and SIGKILL only at the end."""
    if proc.poll() is None:
        if not signalled:
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill(proc)
    return proc.wait()


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


@pytest.fixture(scope='module')
def busy():
    """Two busy-loop processes that keep both cores loaded while the loop runs."""
    procs = []
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                                          start_new_session=True))
        yield procs
    finally:
        for p in procs:
            _kill(p)


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """Run the same scenario and duration in-process, lock-step; return topic -> payloads."""
    bag = tmp_path_factory.mktemp('ref') / 'bag'
    # A spurious controller dropout answer (its wall-clock grace) would make the reference
    # itself wrong; the paper scenario has no sensor dropout, so a long grace changes nothing.
    run_lockstep(load_scenario('paper'), duration=DURATION, bag=str(bag),
                 extra={'controller': {'dropout_grace': 1.0}}, timeout=300.0)
    return _payloads(bag)


def _payloads(bag) -> dict:
    out = {t: [] for t in LOOP_TOPICS}
    present = [t for t in LOOP_TOPICS if t in bag_topics(bag)]
    for topic, _, data in iter_raw(bag, present):
        out[topic].append(bytes(data))
    return out


def _stamp(data: bytes) -> int:
    """Header stamp (ns) of a CDR message that starts with a Header or a Time."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return sec * 10**9 + nanosec


def _run_recipe(tmp_path, env, extra_plant=()):
    """Run the README's four processes; return plant exit code, logs and the bag path."""
    bag = tmp_path / 'bag'
    common = ['--ros-args', '--params-file', PARAMS]
    procs = {}
    try:
        procs['recorder_node'] = _start([BIN / 'recorder_node', *common, '-p',
                                         f'bag_path:={bag}'], env, tmp_path / 'recorder.log')
        procs['controller_node'] = _start([BIN / 'controller_node', *common], env,
                                          tmp_path / 'controller.log')
        procs['trajectory_node'] = _start([BIN / 'trajectory_node', *common], env,
                                          tmp_path / 'trajectory.log')
        procs['plant_node'] = _start([BIN / 'plant_node', *common, '-p',
                                      f'duration:={DURATION}', *extra_plant], env,
                                     tmp_path / 'plant.log')
        try:
            rc = procs['plant_node'].wait(timeout=240)
        except subprocess.TimeoutExpired:
            rc = None
        # What the other nodes do after the plant's end: the controller's watchdog sends one
        # zero wrench; give the recorder time to write it and the plant's last diagnostics.
        time.sleep(1.0)
        for p in procs.values():        # SIGINT to all first, then wait for each
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        codes = {n: _stop(p, signalled=True) for n, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                _kill(p)
    logs = {n: (tmp_path / f'{n.split("_")[0]}.log').read_text() for n in procs}
    return rc, codes, logs, bag


@pytest.mark.parametrize('exe', ['plant_node', 'controller_node', 'trajectory_node',
                                 'recorder_node', 'replay_node', 'auv-nn'])
def test_console_scripts_installed(exe):
    """Every executable of setup.py is installed next to the interpreter."""
    assert (BIN / exe).exists(), f'{exe} missing in {BIN}: pip install -e . first'


@pytest.mark.parametrize('run', range(RUNS))
def test_four_processes_under_load_give_the_in_process_bag(run, tmp_path, ros_env, reference,
                                                           busy):
    """
    The README's four processes beside two busy loops record the in-process lock-step bag.

    The reference is computed first, without the busy loops.  Message for message (CDR
    payloads of every loop topic), step 0 included on every topic.
    """
    rc, codes, logs, bag = _run_recipe(tmp_path, ros_env)
    assert rc == 0, f'plant exit {rc}:\n{logs["plant_node"]}'
    # The exit status of the other nodes on SIGINT has its own test (issue 9, item 3); here
    # the bag must be complete.
    assert (bag / 'metadata.yaml').exists(), f'exit codes {codes}\n{logs["recorder_node"]}'
    got = _payloads(bag)
    for topic in LOOP_TOPICS:
        if topic != '/controller/weights':
            assert got[topic] and _stamp(got[topic][0]) == 0, (
                f'{topic}: the bag misses step 0 ({len(got[topic])} messages)')
    # After the plant's end the controller's watchdog adds a zero wrench stamped with the last
    # step (README: what the other nodes do then).
    last = (STEPS - 1) * 10**6
    wrenches = got['/wrench']
    if len(wrenches) > STEPS and _stamp(wrenches[-1]) == last and not any(wrenches[-1][-48:]):
        wrenches = wrenches[:-1]
    stamps = [_stamp(d) for d in wrenches]
    computed = {_stamp(d) for d in got['/controller/tau_cmd']}
    # Telemetry comes at 100 Hz of simulated time (telemetry_rate): every 10 ms step.
    answered = len(stamps) - len(set(stamps)) + sum(
        t not in computed for t in stamps if t % 10_000_000 == 0)
    # In lock-step the controller waits for each step's inputs however long they take: a
    # wrench it did not compute (a dropout answer) or two wrenches for one step are defects
    # (the other steps' wrenches are compared with the reference below).
    assert not answered, (f'{answered} wrenches not computed from the odom of their step\n'
                          f'{logs["controller_node"]}')
    got['/wrench'] = wrenches
    assert len(reference['/odom']) == STEPS
    for topic in LOOP_TOPICS:
        want, have = reference[topic], got[topic]
        assert len(have) == len(want), f'{topic}: {len(have)} messages, expected {len(want)}'
        diff = [k for k, (a, b) in enumerate(zip(want, have)) if a != b]
        assert not diff, f'{topic}: {len(diff)} messages differ, first at index {diff[0]}'
    # Only step 0 may wait: the controller and the trajectory node hold their first answer
    # until their readers are matched (wait_for_subscribers); no later step waits.
    waits = [line for line in logs['plant_node'].splitlines()
             if 'waiting' in line and '(step 0)' not in line]
    assert not waits, logs['plant_node']


class DiagnosticsListener:
    """Collect the /diagnostics statuses of one node name in a context of the test process."""

    def __init__(self, name: str):
        self.name = name
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('diagnostics_listener', context=self.context)
        self.statuses = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 100)
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)

    def _on(self, msg):
        for s in msg.status:
            if s.name == self.name:
                level = s.level if isinstance(s.level, int) else ord(s.level)
                self.statuses.append((level, s.message, {v.key: v.value for v in s.values}))

    def spin_until(self, proc, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return True
            if proc.poll() is not None and until is None:
                break
        return False

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_realtime_plant_reports_falling_behind(tmp_path, ros_env):
    """At a rate no machine holds in Python the plant WARNs with the achieved rate and lag."""
    rate = 10000.0
    listener = DiagnosticsListener('plant: odom')
    proc = _start([BIN / 'plant_node', '--ros-args', '-p', 'mode:=realtime', '-p',
                   f'rate:={rate}', '-p', 'vehicle:=remus100_prestero_neutral'], ros_env,
                  tmp_path / 'plant.log')
    try:
        behind = listener.spin_until(proc, 60.0, lambda: any(
            level == 1 and 'achieved_rate' in values for level, _, values in listener.statuses))
    finally:
        rc = _stop(proc)
        listener.close()
    log = (tmp_path / 'plant.log').read_text()
    assert rc == 0, log
    assert behind, f'no WARN with the achieved rate on /diagnostics: {listener.statuses}\n{log}'
    level, message, values = next(s for s in listener.statuses if s[0] == 1)
    assert 'behind real time' in message
    achieved = float(values['achieved_rate'])
    assert 0.0 < achieved < 0.9 * rate
    assert float(values['lag_s']) > 0.0
    assert 'falling behind real time' in log and 'steps/s of 10000' in log, log


def test_plant_refuses_use_sim_time(tmp_path, ros_env):
    """The plant is the clock source: use_sim_time is one clear line and exit 2, no hang."""
    proc = subprocess.Popen([str(BIN / 'plant_node'), '--ros-args', '-p', 'use_sim_time:=true'],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        _stop(proc)
        out, err = proc.communicate()
        pytest.fail(f'plant_node with use_sim_time:=true did not exit: {out}{err}')
    lines = [ln for ln in (out + err).splitlines() if ln.strip()]
    assert proc.returncode == 2, out + err
    assert len(lines) == 1 and 'use_sim_time' in lines[0] and 'clock source' in lines[0], lines
    assert 'Traceback' not in err


def test_plant_ends_after_duration_with_a_last_status(tmp_path, ros_env):
    """
    After duration the plant logs the end, publishes a final status and exits 0.

    7 s: a participant whose first announcements were lost on a loaded machine is found at
    the next periodic one, 3 s later; the final status is only seen once the listener has
    found the plant.
    """
    listener = DiagnosticsListener('plant: odom')
    proc = _start([BIN / 'plant_node', '--ros-args', '-p', 'mode:=realtime', '-p',
                   'rate:=100.0', '-p', 'duration:=7.0'], ros_env, tmp_path / 'plant.log')
    try:
        listener.spin_until(proc, 60.0)
        listener.spin_until(proc, 0.5, lambda: False)
        rc = proc.wait(timeout=30)
    finally:
        _stop(proc)
        listener.close()
    log = (tmp_path / 'plant.log').read_text()
    assert rc == 0, log
    assert 'finished: 700 steps' in log, log
    finals = [s for s in listener.statuses if s[1] == 'finished']
    assert finals, f'no final status on /diagnostics: {listener.statuses}'
    assert finals[-1][0] == 0 and finals[-1][2]['step'] == '700'


def test_lockstep_plant_gives_up_with_nonzero_exit(tmp_path, ros_env):
    """lockstep_give_up ends a plant whose wrench never comes with status 1 and one error."""
    proc = _start([BIN / 'plant_node', '--ros-args', '-p', 'wait_for_subscribers:=0', '-p',
                   'lockstep_timeout:=0.2', '-p', 'lockstep_give_up:=1.0'], ros_env,
                  tmp_path / 'plant.log')
    try:
        rc = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        rc = None
    finally:
        _stop(proc)
    log = (tmp_path / 'plant.log').read_text()
    assert rc == 1, log
    assert 'lockstep_give_up' in log and 'giving up' in log and 'Traceback' not in log, log
    assert 'advancing with the last wrench' not in log
